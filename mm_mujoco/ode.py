"""The ideal backend: system (2) under the Theorem 1 controller, integrated by a stiff solver.

The run ends with a recorded outcome, never an exception: ``reached`` (end-effector in the target
disc, every |ν_r| < sim.speed_tol), ``stalled`` (the same speeds and every |G_r/δ_r| < sim.stall_tol
outside the target: the quasi-static velocity −G/δ the controller tends to is ~0),
``collision`` (a W, EO or RO avoidance function ≤ 0), ``constraint_violation`` (an S or U function
≤ 0), ``timeout`` (sim.t_max), ``diverged`` (non-finite state or solver failure).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from scipy import integrate

from .controller import _control_kernel, _rhs_jacobian_kernel, _rhs_kernel
from .potentials import family_minima_kernel_args, state_minima
from .results import Run
from .scenario import ControlParams, Scenario

_SOLVERS = {"LSODA": integrate.LSODA, "BDF": integrate.BDF, "Radau": integrate.Radau}
_COLLISION_FAMILIES = (0, 1, 2)  # W, EO, RO


def classify(scenario: Scenario, state: np.ndarray, minima: np.ndarray) -> str | None:
    """The outcome a state ends the run with, or None to go on (shared by both backends)."""
    if not np.all(np.isfinite(state)):
        return "diverged"
    if np.any(minima[list(_COLLISION_FAMILIES)] <= 0):
        return "collision"
    if np.any(minima[3:] <= 0):
        return "constraint_violation"
    n = scenario.n
    nu = state[n + 3 :]
    if np.max(np.abs(nu)) >= scenario.sim.speed_tol:
        return None
    inside = math.hypot(*(state[:2] - scenario.target_center)) <= scenario.target_radius
    if inside:
        return "reached"
    big_g = _control_kernel(state, *scenario.params)[1]
    if np.max(np.abs(big_g / scenario.params.delta)) < scenario.sim.stall_tol:
        return "stalled"
    return None


def sample_signals(params: ControlParams, states: np.ndarray) -> tuple[np.ndarray, ...]:
    """u (T, n+2), L (T,), L̇ (T,) and family minima (T, 5) at each sampled state."""
    count = states.shape[0]
    n_nu = params.delta.shape[0]
    u = np.empty((count, n_nu))
    lyap = np.empty(count)
    ldot = np.empty(count)
    minima = np.empty((count, 5))
    avoid_args = family_minima_kernel_args(params)
    for i in range(count):
        u[i], _, _, lyap[i], ldot[i] = _control_kernel(states[i], *params)
        minima[i] = state_minima(avoid_args, states[i])
    return u, lyap, ldot, minima


def simulate(
    scenario: Scenario, progress: Callable[[float], None] | None = None
) -> Run:
    """Integrate system (2) from ``scenario.initial_state`` until an outcome (see module doc)."""
    start_wall = time.perf_counter()
    params = scenario.params
    sim = scenario.sim
    solver = _SOLVERS[sim.method](
        lambda t, x: _rhs_kernel(x, *params),
        0.0,
        scenario.initial_state.copy(),
        sim.t_max,
        rtol=sim.rtol,
        atol=sim.atol,
        jac=lambda t, x: _rhs_jacobian_kernel(x, *params),
    )
    avoid_args = family_minima_kernel_args(params)
    times = [0.0]
    states = [scenario.initial_state.copy()]
    next_sample = sim.output_dt
    outcome, message = None, ""
    while outcome is None:
        step_message = solver.step()
        t, x = solver.t, solver.y
        if solver.status == "failed":
            outcome, message = "diverged", f"solver failed at t = {t:.4g}: {step_message}"
            break
        if next_sample <= t:
            dense = solver.dense_output()
            while next_sample <= t:
                times.append(next_sample)
                states.append(dense(next_sample))
                next_sample = sim.output_dt * (len(times))
        outcome = classify(scenario, x, state_minima(avoid_args, x))
        if outcome is None and solver.status == "finished":
            outcome = "timeout"
        if progress is not None:
            progress(t)
    if times[-1] < solver.t:
        times.append(solver.t)
        states.append(solver.y.copy())
    t_arr = np.asarray(times)
    state_arr = np.asarray(states)
    u, lyap, ldot, minima = sample_signals(params, state_arr)
    if not message:
        message = describe_outcome(outcome, scenario, state_arr[-1], minima[-1], t_arr[-1])
    return Run(
        scenario=scenario, backend="ode", outcome=outcome, t=t_arr, state=state_arr, u=u, L=lyap,
        Ldot=ldot, minima=minima, wall_time_s=time.perf_counter() - start_wall, message=message,
        extra_summary={"solver": sim.method, "solver_steps": int(getattr(solver, "nfev", 0))},
    )  # fmt: skip


def describe_outcome(outcome: str, scenario: Scenario, state, minima, t: float) -> str:
    """A one-line description of how a run ended (shared by both backends)."""
    dist = math.hypot(*(state[:2] - scenario.target_center))
    if outcome == "reached":
        return f"end-effector in the target at t = {t:.2f} s"
    if outcome == "stalled":
        return f"stalled {dist:.2f} m from the target at t = {t:.2f} s (G/δ ≈ 0, ν ≈ 0)"
    if outcome == "timeout":
        return f"t_max = {t:.1f} s reached {dist:.2f} m from the target"
    if outcome in ("collision", "constraint_violation"):
        from .potentials import FAMILIES

        fam = [FAMILIES[i] for i in range(5) if minima[i] <= 0]
        return f"avoidance function(s) {', '.join(fam)} ≤ 0 at t = {t:.3f} s"
    return f"non-finite state at t = {t:.3g} s"


def propagate(scenario: Scenario, state: np.ndarray, horizon: float) -> np.ndarray:
    """Integrate the ideal closed loop from ``state`` for ``horizon`` seconds; the end state.

    Used by the fidelity comparison to re-synchronise the ODE with a measured MuJoCo state.
    """
    params = scenario.params
    sim = scenario.sim
    result = integrate.solve_ivp(
        lambda t, x: _rhs_kernel(x, *params), (0.0, horizon), np.asarray(state, dtype=float),
        method=sim.method, rtol=sim.rtol, atol=sim.atol,
        jac=lambda t, x: _rhs_jacobian_kernel(x, *params),
    )  # fmt: skip
    if not result.success:
        return np.full_like(np.asarray(state, dtype=float), np.nan)
    return result.y[:, -1]
