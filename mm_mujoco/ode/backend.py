"""The ideal backend: system (2) under the Theorem 1 controller, integrated by a stiff solver.

The run ends with a recorded outcome, never an exception (the rules: :mod:`mm_mujoco.outcomes`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import numpy as np
from scipy import integrate

from mm_mujoco import outcomes
from mm_mujoco.guidance.legs import Legs
from mm_mujoco.outcomes import Ending, Outcome
from mm_mujoco.robot_models import model_of
from mm_mujoco.runs.results import Run
from mm_mujoco.scenario import Scenario

_SOLVERS = {"LSODA": integrate.LSODA, "BDF": integrate.BDF, "Radau": integrate.Radau}
# The solver is stuck when this many steps advance the time by less than this in all: the
# closed loop at a barrier (a normal step here is 1e-4..1e-1 s; stuck ones are 1e-12..1e-9 s).
_STUCK_STEPS, _STUCK_SPAN_S = 500, 1e-6
__all__ = ["propagate", "simulate"]


def _solver(scenario: Scenario, t0: float, x0: np.ndarray) -> integrate.OdeSolver:
    model, sim = model_of(scenario), scenario.sim  # robot.model: its compiled closed loop
    args = model.kernel_args(scenario)  # bound once per leg (the leg's target)
    return _SOLVERS[sim.method](
        lambda t, x: model.rhs_kernel(x, *args), t0, x0, sim.t_max, rtol=sim.rtol, atol=sim.atol,
        jac=lambda t, x: model.jacobian_kernel(x, *args),
    )  # fmt: skip


def simulate(scenario: Scenario, progress: Callable[[float], None] | None = None) -> Run:
    """Integrate system (2) from ``scenario.initial_state`` until an outcome (see module doc).

    A guided run (``guidance.mode: route``) is integrated leg by leg: each leg is system (2)
    under Theorem 1 with the target moved to its waypoint, started from where the last one
    ended (:mod:`mm_mujoco.guidance.legs`); unguided, the one leg is the paper's problem.
    """
    start_wall = time.perf_counter()
    sim = scenario.sim
    legs = Legs.of(scenario)
    model = model_of(scenario)
    avoid_args = model.avoidance_args(model.kernel_args(scenario))  # the same for every leg
    times = [0.0]
    states = [scenario.initial_state.copy()]
    next_sample = sim.output_dt
    ending, steps = None, 0
    last = (0.0, scenario.initial_state.copy())  # the last finite step end
    recent: deque[float] = deque(maxlen=_STUCK_STEPS + 1)  # the times of the last steps
    while ending is None:
        solver = _solver(legs.leg_scenario(), *last)
        next_leg = False
        while ending is None and not next_leg:
            try:
                step_message = solver.step()
            except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # BDF: NaN in its LU
                step_message = f"{type(exc).__name__}: {exc}"
                solver.status = "failed"
            t, x = solver.t, solver.y
            if solver.status == "failed" or not np.all(np.isfinite(x)):
                ending = Ending(*_broken_step(step_message if solver.status == "failed" else None, last))
                break
            last = (t, x.copy())
            recent.append(t)
            if len(recent) == recent.maxlen and t - recent[0] < _STUCK_SPAN_S:
                ending = outcomes.barrier_reached(scenario, model.family_minima(avoid_args, x), t, (t - recent[0]) / _STUCK_STEPS)
            if next_sample <= t:
                dense = solver.dense_output()
                while next_sample <= t:
                    times.append(next_sample)
                    states.append(dense(next_sample))
                    next_sample = sim.output_dt * (len(times))
            if ending is None:
                outcome = legs.rules.check(t, x, model.family_minima(avoid_args, x))
                ending, next_leg = legs.step_end(x, t, outcome)
            if ending is None and solver.status == "finished":
                ending = Ending(Outcome.TIMEOUT, "")
            if progress is not None:
                progress(t)
        steps += int(getattr(solver, "nfev", 0))
    if times[-1] < last[0]:
        times.append(last[0])
        states.append(last[1])
    t_arr = np.asarray(times)
    state_arr = np.asarray(states)
    u, lyap, ldot, minima = legs.signals(t_arr, state_arr)
    outcome, message = ending
    return Run(
        scenario=scenario, backend="ode", outcome=outcome, t=t_arr, state=state_arr, u=u, L=lyap,
        Ldot=ldot, minima=minima, wall_time_s=time.perf_counter() - start_wall, message=message,
        extra_arrays=legs.arrays(t_arr),
        extra_summary={"solver": sim.method, "solver_steps": steps, **legs.summary()},
    ).described()  # fmt: skip


def _broken_step(failure: str | None, last: tuple[float, np.ndarray]) -> tuple[Outcome, str]:
    """A step that failed or left the state non-finite: the run ends at the last finite step end
    (which the caller records), as ``diverged``."""
    if failure is not None:
        return outcomes.solver_failure(last[0], failure)
    return Outcome.DIVERGED, f"non-finite state after t = {last[0]:.6g} s (the last finite state is recorded)"


def propagate(scenario: Scenario, state: np.ndarray, horizon: float, target: np.ndarray | None = None) -> np.ndarray:
    """Integrate the ideal closed loop from ``state`` for ``horizon`` seconds; the end state.

    Used by the fidelity comparison to re-synchronise the ODE with a measured MuJoCo state
    (``target``: the active leg's target of a guided run; default the scenario's).
    """
    params = scenario.params if target is None else scenario.params._replace(target=np.asarray(target, float))
    model = model_of(scenario)
    args = model.kernel_args(scenario, params)
    sim = scenario.sim
    result = integrate.solve_ivp(
        lambda t, x: model.rhs_kernel(x, *args), (0.0, horizon), np.asarray(state, dtype=float),
        method=sim.method, rtol=sim.rtol, atol=sim.atol,
        jac=lambda t, x: model.jacobian_kernel(x, *args),
    )  # fmt: skip
    if not result.success:
        return np.full_like(np.asarray(state, dtype=float), np.nan)
    return result.y[:, -1]
