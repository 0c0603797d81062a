"""The acceleration controller of Theorem 1: u = −(δ ∘ ν + G) / g with G = B(q)ᵀ ∇_q L.

Done exactly (paper-notes, "Lyapunov function and controller"): G includes the chain rule through
every body centre p_m(q) and the explicit θ-dependence of the S terms. The printed G_{m+2} is
*not* used (it keeps only the ℓm term of each sum). With this u, dL/dt = −Σ δ_r ν_r² exactly.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from mm_mujoco.lbcs.kinematics import input_matrix
from mm_mujoco.lbcs.potentials import _lyapunov_kernel, _state_minima_kernel
from mm_mujoco.scenario import ControlParams


class ControlOutput(NamedTuple):
    """u (n+2,), G = Bᵀ∇_qL (n+2,), g (n+2,), L, and L̇ along system (2) under u."""

    u: np.ndarray
    G: np.ndarray
    g: np.ndarray
    L: float
    Ldot: float


@njit(cache=True)
def _control_kernel(state, *params):
    p = ControlParams(*params)  # the fields by name (numba passes them as a plain tuple)
    delta = p.delta
    n3 = state.shape[0] - delta.shape[0]
    value, grad_q, g = _lyapunov_kernel(state, *params)
    b = input_matrix(state[:n3], p.lengths)
    big_g = b.T @ grad_q
    nu = state[n3:]
    u = -(delta * nu + big_g) / g
    ldot = np.dot(big_g, nu) + np.sum(g * nu * u)
    return u, big_g, g, value, ldot


@njit(cache=True)
def _rhs_kernel(state, *params):
    p = ControlParams(*params)
    n3 = state.shape[0] - p.delta.shape[0]
    u, big_g, g, value, ldot = _control_kernel(state, *params)
    out = np.empty(state.shape[0])
    out[:n3] = input_matrix(state[:n3], p.lengths) @ state[n3:]
    out[n3:] = u
    return out


@njit(cache=True)
def _rhs_jacobian_kernel(state, *params):
    """Central-difference Jacobian of the closed-loop vector field (for the stiff solvers)."""
    dim = state.shape[0]
    jac = np.empty((dim, dim))
    probe = state.copy()
    for i in range(dim):
        step = 1e-7 * max(1.0, abs(state[i]))
        probe[i] = state[i] + step
        plus = _rhs_kernel(probe, *params)
        probe[i] = state[i] - step
        minus = _rhs_kernel(probe, *params)
        probe[i] = state[i]
        jac[:, i] = (plus - minus) / (2.0 * step)
    return jac


def control(params: ControlParams, state: np.ndarray) -> np.ndarray:
    """u = (u1, u2, u3..u_{n+2}) at state x (Theorem 1): platform and link accelerations."""
    return _control_kernel(np.asarray(state, dtype=float), *params)[0]


def evaluate(params: ControlParams, state: np.ndarray) -> ControlOutput:
    """u, G, g, L and L̇ at state x (Theorem 1)."""
    u, big_g, g, value, ldot = _control_kernel(np.asarray(state, dtype=float), *params)
    return ControlOutput(u, big_g, g, float(value), float(ldot))


def closed_loop_rhs(params: ControlParams, state: np.ndarray) -> np.ndarray:
    """ẋ of system (2) under the controller: (B(q)ν, u)."""
    return _rhs_kernel(np.asarray(state, dtype=float), *params)


def closed_loop_jacobian(params: ControlParams, state: np.ndarray) -> np.ndarray:
    """∂ẋ/∂x of the closed loop by central differences (for the stiff ODE solvers)."""
    return _rhs_jacobian_kernel(np.asarray(state, dtype=float), *params)


def sample_signals(params: ControlParams, states: np.ndarray) -> tuple[np.ndarray, ...]:
    """u (T, n+2), L (T,), L̇ (T,) and family minima (T, 5) at each sampled state (both backends)."""
    return _signals_kernel(np.asarray(states, dtype=float), *params)


@njit(cache=True)
def _signals_kernel(states, *params):
    """:func:`sample_signals`' loop, compiled (a run's thousands of samples)."""
    p = ControlParams(*params)
    count = states.shape[0]
    u = np.empty((count, p.delta.shape[0]))
    lyap = np.empty(count)
    ldot = np.empty(count)
    minima = np.empty((count, 5))
    for i in range(count):
        state = np.ascontiguousarray(states[i])
        u[i], _, _, lyap[i], ldot[i] = _control_kernel(state, *params)
        minima[i] = _state_minima_kernel(state, p.lengths, p.radii, p.workspace, p.ell_center, p.ell_axes,
                                         p.ell_rotation, p.rod_start, p.rod_end, p.nu_max)  # fmt: skip
    return u, lyap, ldot, minima
