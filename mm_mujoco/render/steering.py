"""The car's steering angle and gear in a video: an overlay
(:class:`mm_mujoco.render.overlays.Overlay`) for runs of the car model.

Each frame gets a line on the ground from the front axle along the steered direction θ0 + φ
(the bicycle model's front wheel), cyan while the gear is forward and red while reversing,
and two text rows: φ against the servo's authority φ_s, and the gear (σ and forward/reverse).
The line is computed from the recorded state, so an ODE run and a MuJoCo run draw the same.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.render.scene import LegendEntry, OverlayItems, Polyline
from mm_mujoco.scenario import Scenario

FORWARD_RGBA = (0.1, 0.75, 0.95, 1.0)  # cyan: apart from the green target and the orange arm
REVERSE_RGBA = (0.95, 0.1, 0.1, 1.0)  # red
_WIDTH = 1 / 120  # line width [px] per pixel of frame height
_LENGTH = 1.0  # × ℓ0: the steering line's length
_LIFT = 0.03  # [m] above the ground


def gear_word(sigma: float) -> str:
    """'forward' for σ ≥ 0, 'REVERSE' otherwise (the sign is the gear the model drives in)."""
    return "forward" if sigma >= 0.0 else "REVERSE"


class SteeringOverlay:
    """φ and the gear of each sample, from the run's ``state`` (columns ``phi``, ``gear``)."""

    max_geoms = 1

    def __init__(self, scenario: Scenario, state_names: Sequence[str]) -> None:
        self._n = scenario.n
        self._lengths = scenario.lengths
        self._wheelbase = float(scenario.platform_length)
        self._phi_at = list(state_names).index("phi")
        self._gear_at = list(state_names).index("gear")
        self._authority = math.degrees(scenario.car.steer_limit * scenario.phi_max)

    def legend(self) -> Sequence[LegendEntry]:
        return [LegendEntry("steering (forward)", FORWARD_RGBA),
                LegendEntry("steering (reverse)", REVERSE_RGBA)]  # fmt: skip

    def frame(self, samples, index: int) -> OverlayItems:  # samples: render_overlays.Samples
        state = samples.arrays["state"][index]
        phi, sigma = float(state[self._phi_at]), float(state[self._gear_at])
        return OverlayItems((self.line(state, phi, sigma),), self.rows(phi, sigma))

    def rows(self, phi: float, sigma: float) -> tuple[tuple[str, str], ...]:
        # ASCII only: MuJoCo's overlay font has no φ, σ or °
        return (("steering angle", f"{math.degrees(phi):+.1f} deg (max {self._authority:.0f})"),
                ("gear", f"{gear_word(sigma)} ({sigma:+.2f})"))  # fmt: skip

    def line(self, state: np.ndarray, phi: float, sigma: float) -> Polyline:
        """From the front axle (p0 + ℓ0/2 e(θ0)) along θ0 + φ, coloured by the gear."""
        theta0 = float(state[2])
        centre = body_centres(np.ascontiguousarray(state[: self._n + 3]), self._lengths)[0]
        front = centre + 0.5 * self._wheelbase * np.array([math.cos(theta0), math.sin(theta0)])
        tip = front + _LENGTH * self._wheelbase * np.array([math.cos(theta0 + phi), math.sin(theta0 + phi)])
        points = np.array([[*front, _LIFT], [*tip, _LIFT]])
        return Polyline(points, _WIDTH, FORWARD_RGBA if sigma >= 0.0 else REVERSE_RGBA)


#: the overlays each ``robot.model`` adds to every video (:func:`render_overlays.default_overlays`)
MODEL_OVERLAYS = {"car": (SteeringOverlay,)}
