"""The paper's model (Sec. II): q = (x, y, θ0..θn), ν = (v0, ω0..ωn), an independent yaw rate ω0.

A thin wrapper over the kernels in :mod:`mm_mujoco.lbcs.controller` and :mod:`mm_mujoco.lbcs.potentials`:
the same compiled functions on the same arguments, so runs are bit-for-bit unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
from numba import njit

from mm_mujoco.lbcs import controller, potentials
from mm_mujoco.lbcs.kinematics import input_matrix
from mm_mujoco.robot_models.base import RobotModel
from mm_mujoco.robot_models.loop import register_loop_kernels
from mm_mujoco.scenario import DELTA_AT, LENGTHS_AT, NU_MAX_AT, ControlParams, Scenario


def theta_names(n: int) -> tuple[str, ...]:
    return tuple(f"theta{k}" for k in range(n + 1))


@njit(cache=True)
def _held_rhs(state, u, lengths):
    """System (2) with ν̇ = u held: ẋ = (B(q)ν, u)."""
    n3 = state.shape[0] - u.shape[0]
    out = np.empty(state.shape[0])
    out[:n3] = input_matrix(state[:n3], lengths) @ state[n3:]
    out[n3:] = u
    return out


@njit(cache=True)
def _held_rk4(state, u, lengths, dt, substeps):
    """Classical Runge–Kutta over one interval with u held: ν is linear in t (integrated exactly),
    q̇ = B(q)ν is smooth and non-stiff (the stiffness of system (2) is in the feedback, held here)."""
    x = state.copy()
    h = dt / substeps
    for _ in range(substeps):
        k1 = _held_rhs(x, u, lengths)
        k2 = _held_rhs(x + 0.5 * h * k1, u, lengths)
        k3 = _held_rhs(x + 0.5 * h * k2, u, lengths)
        k4 = _held_rhs(x + h * k3, u, lengths)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


class PaperModel(RobotModel):
    """System (2) of the paper with the Theorem 1 controller."""

    name = "paper"

    def state_names(self, n: int) -> tuple[str, ...]:
        return ("x", "y", *theta_names(n), "v0", *(f"omega{k}" for k in range(n + 1)))

    def u_names(self, n: int) -> tuple[str, ...]:
        return tuple(f"u{r}" for r in range(1, n + 3))

    def omega_labels(self, n: int) -> tuple[str, ...]:
        return tuple(f"ω{k}" for k in range(n + 1))

    def default_omega(self, paper_omega: list) -> list:
        return list(paper_omega)

    def initial_state(self, ee, theta, v0: float, omega, extras: Mapping[str, float]) -> np.ndarray:
        return np.concatenate([ee, theta, [v0], omega])

    def paper_view(self, scenario: Scenario, states: np.ndarray) -> np.ndarray:
        return np.asarray(states, dtype=float)

    def kernel_args(self, scenario: Scenario, params: ControlParams | None = None) -> tuple:
        return tuple(scenario.params if params is None else params)

    def loop_model(self, args: tuple) -> PaperLoop:
        return PaperLoop()

    rhs_kernel = staticmethod(controller._rhs_kernel)
    jacobian_kernel = staticmethod(controller._rhs_jacobian_kernel)
    control_kernel = staticmethod(controller._control_kernel)

    def sample_signals(self, args: tuple, states: np.ndarray) -> tuple[np.ndarray, ...]:
        return controller.sample_signals(ControlParams(*args), states)

    def held_step(self, args: tuple, x: np.ndarray, u: np.ndarray, dt: float, substeps: int) -> np.ndarray:
        return _held_rk4(x, u, args[LENGTHS_AT], dt, substeps)

    def gradient(self, args: tuple, state: np.ndarray) -> np.ndarray:
        return potentials.gradient(ControlParams(*args), state)

    def delta(self, args: tuple) -> np.ndarray:
        return args[DELTA_AT]

    def avoidance_args(self, args: tuple) -> tuple:
        return potentials.family_minima_kernel_args(ControlParams(*args))

    def family_minima(self, avoid_args: tuple, state: np.ndarray) -> np.ndarray:
        return potentials.state_minima(avoid_args, state)

    def avoidance(self, scenario: Scenario, state: np.ndarray) -> dict[str, np.ndarray]:
        return potentials.avoidance(scenario.params, state)

    def singularity_labels(self, n: int) -> tuple[str, ...]:
        labels = []
        for i in range(2 * n - 1):
            m = i // 2 + 2
            labels.append(f"θ{m} must satisfy 0 < |θ{m}| < π (a singular arm pose)")
        labels[-1] = "θ1 must lie in (−π/2, π/2)"
        return tuple(labels)


# ---------------------------------------------------------------- MuJoCo loop hooks (robot_models.loop)
class PaperLoop(NamedTuple):
    """Nothing: the paper model's state is all measured."""


@njit(cache=True)
def _loop_read_speeds(mk, lay, views, state):
    """v0 (rear-axle velocimeter), ω0 (chassis yaw rate), ω1..ωn (hinges)."""
    n = lay.n
    state[n + 3] = views.sensordata[lay.vel]
    state[n + 4] = views.sensordata[lay.angvel + 2]
    for k in range(n):
        state[n + 5 + k] = views.qvel[lay.arm_dof[k]]


@njit(cache=True)
def _loop_control(mk, state, args):
    u, big_g = controller._control_kernel(state, *args)[:2]
    return u, big_g, 0.0, 0.0


@njit(cache=True)
def _loop_bounds(mk, args):
    return args[NU_MAX_AT], args[DELTA_AT]


@njit(cache=True)
def _loop_gain(mk, state, args):
    return controller._control_kernel(state, *args)[2]


@njit(cache=True)
def _loop_remember(mk, state, args, g_v, g_w):
    """No extra states."""


@njit(cache=True)
def _loop_advance(mk, state, h):
    """No extra states."""


@njit(cache=True)
def _loop_avoidance(mk, state, avoid_args):
    return potentials._avoidance_kernel(state, *avoid_args)


register_loop_kernels(
    PaperLoop,
    read_speeds=_loop_read_speeds,
    control=_loop_control,
    bounds=_loop_bounds,
    gain=_loop_gain,
    remember=_loop_remember,
    advance=_loop_advance,
    avoidance=_loop_avoidance,
)
