"""Car geometry shared by the model builder and the control loop: turning limit, Ackermann, wheels."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mm_mujoco.robot_models import model_of
from mm_mujoco.scenario import Scenario

WHEEL_NAMES = ("rear_left", "rear_right", "front_left", "front_right")


def max_curvature(scenario: Scenario) -> float:
    """κ_max = tan φ_max / ℓ0 [1/m]: the tightest turn of the bicycle model (ρ_min = ℓ0/tan φ_max)."""
    return math.tan(scenario.phi_max) / scenario.platform_length


@njit(cache=True)
def ackermann(curvature: float, wheelbase: float, track: float) -> tuple[float, float]:
    """Front-wheel steering angles (left, right) [rad] for a path curvature κ of the rear axle.

    Each front wheel points perpendicular to the line from the turning centre:
    tan φ_left = ℓ0 κ / (1 − κ b0/2), tan φ_right = ℓ0 κ / (1 + κ b0/2).
    """
    half = 0.5 * track * curvature
    return (
        math.atan2(wheelbase * curvature, 1.0 - half),
        math.atan2(wheelbase * curvature, 1.0 + half),
    )


def steer_limit(scenario: Scenario) -> float:
    """Largest wheel steering angle [rad]: the inner wheel at the tightest turn (φ_max, bicycle)."""
    kappa = max_curvature(scenario)
    return max(abs(a) for a in ackermann(kappa, scenario.platform_length, scenario.platform_width))


def initial_curvature(scenario: Scenario) -> float:
    """Rear-axle path curvature ω0/v0 of the initial state, limited to ±κ_max (0 at rest)."""
    n = scenario.n
    x0 = model_of(scenario).initial_paper_state(scenario)  # ω0 the yaw rate for every model
    v0, w0 = x0[n + 3], x0[n + 4]
    if abs(v0) < 1e-9:
        return 0.0
    kappa_max = max_curvature(scenario)
    return float(np.clip(w0 / v0, -kappa_max, kappa_max))


def wheel_offsets(scenario: Scenario) -> dict[str, np.ndarray]:
    """Wheel centres in the chassis frame (origin at p_0) [m]: axles at ∓ℓ0/2, track b0."""
    half_l, half_b = scenario.platform_length / 2, scenario.platform_width / 2
    return {
        "rear_left": np.array([-half_l, half_b, 0.0]),
        "rear_right": np.array([-half_l, -half_b, 0.0]),
        "front_left": np.array([half_l, half_b, 0.0]),
        "front_right": np.array([half_l, -half_b, 0.0]),
    }
