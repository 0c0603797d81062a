"""Names of the recorded columns: the paper state, the control u and the per-sample extras.

One home for naming (:func:`column_names`), so the run directory, :meth:`Run.frame`, the environment's
observations and the plots agree; a kinematic model with another state only changes this function.
"""

from __future__ import annotations

from typing import NamedTuple

from mm_mujoco.robot_models import model_of
from mm_mujoco.scenario import Scenario


class Columns(NamedTuple):
    """Column names of ``state`` (2n+5), ``u`` (n+2) and of the 2-D per-sample extras that have them."""

    state: tuple[str, ...]
    u: tuple[str, ...]
    extras: dict[str, tuple[str, ...]]


def column_names(scenario: Scenario) -> Columns:
    """The kinematic model's order (``robot.model``): for the paper's (system (2)) state
    x = (x, y, θ0..θn, v0, ω0..ωn) with (x, y) the end-effector, u = (u1, u2, u3..u_{n+2}) =
    (v̇0, ω̇0, ω̇1..ω̇n); the car's adds ``phi`` and ``gear`` and has no ω0 (nor u2)."""
    model = model_of(scenario)
    state = model.state_names(scenario.n)
    u = model.u_names(scenario.n)
    extras = {
        "target": ("target_x", "target_y"),
        "nu_ref": ("v_ref", "omega_ref"),
        "u_applied": tuple(f"{name}_applied" for name in u),
    }
    return Columns(state, u, extras)
