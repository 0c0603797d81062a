"""PROTOTYPE (until ode.py is free): the ODE backend integrating a guided run leg by leg."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from .. import outcomes
from ..ode import _SOLVERS
from ..outcomes import Outcome
from ..results import Run
from ..robot_models import model_of
from ..scenario import Scenario
from .legs import Legs, targets_per_sample


def _solver(scenario: Scenario, t0: float, x0: np.ndarray):
    model, sim = model_of(scenario), scenario.sim
    args = model.kernel_args(scenario)  # the leg's: its target is the leg's waypoint
    return _SOLVERS[sim.method](
        lambda t, x: model.rhs_kernel(x, *args), t0, x0, sim.t_max, rtol=sim.rtol, atol=sim.atol,
        jac=lambda t, x: model.jacobian_kernel(x, *args),
    )  # fmt: skip


def simulate(scenario: Scenario, progress: Callable[[float], None] | None = None) -> Run:
    start_wall = time.perf_counter()
    sim = scenario.sim
    legs = Legs.of(scenario)
    model = model_of(scenario)
    avoid_args = model.avoidance_args(model.kernel_args(scenario))  # the same for every leg
    times, states, leg_of = [0.0], [scenario.initial_state.copy()], [0]
    next_sample = sim.output_dt
    outcome, message, nfev = None, "", 0
    t, x = 0.0, scenario.initial_state.copy()
    while outcome is None:
        leg_sc = legs.leg_scenario()
        solver = _solver(leg_sc, t, x)
        while True:
            step_message = solver.step()
            t, x = solver.t, solver.y
            if solver.status == "failed":
                outcome, message = outcomes.solver_failure(t, step_message)
                break
            if next_sample <= t:
                dense = solver.dense_output()
                while next_sample <= t:
                    times.append(next_sample)
                    states.append(dense(next_sample))
                    leg_of.append(legs.active)
                    next_sample = sim.output_dt * (len(times))
            if progress is not None:
                progress(t)
            outcome, message, next_leg = leg_end(legs, x, t, model.family_minima(avoid_args, x))
            if next_leg and solver.status != "finished":
                break
            if outcome is None and solver.status == "finished":
                outcome = Outcome.TIMEOUT
            if outcome is not None:
                break
        nfev += int(getattr(solver, "nfev", 0))
        x = x.copy()
    if times[-1] < t:
        times.append(t)
        states.append(x.copy())
        leg_of.append(legs.active)
    t_arr, state_arr, leg_arr = np.asarray(times), np.asarray(states), np.asarray(leg_of)
    u, lyap, ldot, minima = _leg_signals(legs, state_arr, leg_arr)
    if not message:
        message = outcomes.describe(outcome, scenario, state_arr[-1], minima[-1], t_arr[-1])
    extra_arrays = {}
    if scenario.guidance.mode != "none":
        extra_arrays = {"target": targets_per_sample(legs.targets, leg_arr)}
    return Run(
        scenario=scenario, backend="ode", outcome=outcome, t=t_arr, state=state_arr, u=u, L=lyap,
        Ldot=ldot, minima=minima, wall_time_s=time.perf_counter() - start_wall, message=message,
        extra_arrays=extra_arrays,
        extra_summary={"solver": sim.method, "solver_steps": nfev,
                       **legs.summary(scenario.initial_state[:2])},
    )  # fmt: skip


def leg_end(legs: Legs, x: np.ndarray, t: float, minima: np.ndarray) -> tuple[str | None, str, bool]:
    """(outcome or None, message, whether the next leg starts) after a step ending at state x.

    An intermediate leg hands over inside the switch radius, or when it comes to rest (at its
    waypoint or stalled, ``on_stall: skip``); a stalled one under ``on_stall: stop`` ends the run.
    """
    if legs.hand_over(x, t):
        return None, "", True
    outcome = outcomes.classify(legs.leg_scenario(), x, minima)
    if legs.is_final or outcome not in (Outcome.REACHED, Outcome.STALLED):
        return outcome, "", False
    if outcome == Outcome.REACHED or legs.on_stall(t):
        if outcome == Outcome.REACHED:
            legs.advance(t)
        return None, "", True
    dist = float(np.hypot(*(x[:2] - legs.target)))
    return Outcome.STALLED, (f"stalled in leg {legs.active + 1} of {len(legs.targets)}, {dist:.2f} m from "
                       f"its waypoint at t = {t:.2f} s (G/δ ≈ 0, ν ≈ 0)"), False  # fmt: skip


def _leg_signals(legs: Legs, states: np.ndarray, leg_of: np.ndarray):
    """u, L, L̇, minima per sample, each under the controller of the sample's leg."""
    model = model_of(legs.scenario)
    u = np.empty((states.shape[0], model.delta(model.kernel_args(legs.scenario)).shape[0]))
    lyap, ldot = np.empty(states.shape[0]), np.empty(states.shape[0])
    minima = np.empty((states.shape[0], 5))
    for j in np.unique(leg_of):
        rows = leg_of == j
        args = model.kernel_args(legs.leg_scenario(j))
        u[rows], lyap[rows], ldot[rows], minima[rows] = model.sample_signals(args, states[rows])
    return u, lyap, ldot, minima
