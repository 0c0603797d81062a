"""The ideal backend: system (2) under the Theorem 1 controller, integrated by a stiff solver.

The run ends with a recorded outcome, never an exception (the rules: :mod:`mm_mujoco.outcomes`).
No accepted step leaves the barrier domain D(L): a step whose end, or an output sample inside
it, has an avoidance function at zero is rejected and retried with a smaller maximum step
(:class:`_LegSolver`). Within a leg L never rises (Theorem 1), so in the exact model no
avoidance function reaches 0; a solver that cannot stay inside all the same ends the run as
``constraint_violation`` and says so (:func:`mm_mujoco.outcomes.barrier_crossed`), never as
``collision``.

With moving obstacles (:mod:`mm_mujoco.robot_models.moving`) the right-hand side takes them where
they are at t, steps are at most as long as lets an obstacle travel a quarter of the smallest
protective radius, and a step is also checked at :data:`_INSIDE_STEP` of it against the
obstacles then; L may rise (∂L/∂t), so a barrier reached is an event of the model there.
"""

from __future__ import annotations

import math
import operator
import time
from collections import deque
from collections.abc import Callable

import numpy as np
from numba import njit
from scipy import integrate

from mm_mujoco import outcomes
from mm_mujoco.guidance.legs import Legs
from mm_mujoco.lbcs.motion import obstacle_minima_kernel
from mm_mujoco.outcomes import Ending, Outcome
from mm_mujoco.robot_models import model_of
from mm_mujoco.robot_models.moving import MovingLoop
from mm_mujoco.runs.results import Run
from mm_mujoco.scenario import Scenario

_SOLVERS = {"LSODA": integrate.LSODA, "BDF": integrate.BDF, "Radau": integrate.Radau}
# The solver is stuck when this many steps advance the time by less than this in all: the
# closed loop at a barrier (a normal step here is 1e-4..1e-1 s; stuck ones are 1e-12..1e-9 s).
_STUCK_STEPS, _STUCK_SPAN_S = 500, 1e-6
# Moving obstacles: the solver creeps when this many steps advance the time by less than this in
# all (a mean step of 1e-5 s; a run's steps average ~5e-3 s, squeezes it escaped ~4e-5 s): an
# obstacle pins the robot and the steps shrink towards, but never reach, the stuck rule's scale.
_CREEP_STEPS, _CREEP_SPAN_S = 10_000, 0.1
# A step that left D(L) is retried from its start with max_step this fraction of its length
# (until the time has passed the rejected step's end); one shorter than _MIN_STEP_S (the stuck
# steps' scale) that still leaves it is where the solver could not stay inside the barrier.
_RETRY_SHRINK, _MIN_STEP_S = 0.25, 1e-12
# Moving obstacles: a step is also checked at these fractions of it (the dense output against the
# obstacles at those times): an obstacle can cross a body inside a step whose ends are clear.
_INSIDE_STEP = (0.25, 0.5, 0.75)
_INSIDE_FRACTIONS = np.array(_INSIDE_STEP)
# The inside-the-step check first reads LSODA's history compiled (:func:`_nordsieck_states`: its
# states within ~1e-12 of SciPy's dense output); moving barriers farther than this above their floors
# there are clear in SciPy's states too, nearer ones are judged on SciPy's (the run stays bit for bit)
_INSIDE_DOUBT = 1e-6
__all__ = ["propagate", "simulate"]


def _solver(
    scenario: Scenario, t0: float, x0: np.ndarray, max_step: float = np.inf, loop: MovingLoop | None = None
) -> integrate.OdeSolver:
    model, sim = model_of(scenario), scenario.sim  # robot.model: its compiled closed loop
    if loop is not None:  # moving obstacles: their known motion in the right-hand side
        solver = _SOLVERS[sim.method](
            loop.rhs,
            t0,
            x0,
            sim.t_max,
            rtol=sim.rtol,
            atol=sim.atol,
            jac=loop.jacobian,
            max_step=min(max_step, loop.max_step),
        )
        solver.fun_single = loop.rhs  # as below: ẋ is float64 already
        return solver
    args = model.kernel_args(scenario)  # bound once per leg (the leg's target)
    rhs_kernel, jacobian_kernel = model.rhs_kernel, model.jacobian_kernel
    rhs = lambda t, x: rhs_kernel(x, *args)  # noqa: E731
    solver = _SOLVERS[sim.method](
        rhs,
        t0,
        x0,
        sim.t_max,
        rtol=sim.rtol,
        atol=sim.atol,
        jac=lambda t, x: jacobian_kernel(x, *args),
        max_step=max_step,
    )
    # SciPy calls fun_single(t, x) per ẋ (counting nfev): without its np.asarray wrapper, a no-op
    # on the kernel's float64 ẋ
    solver.fun_single = rhs
    return solver


class _LegSolver:
    """The stiff solver of one leg (its scenario ``leg``), stepped so that no accepted step
    leaves D(L): :attr:`t`, :attr:`x` are the last accepted step end, :attr:`minima` its (5,)
    family minima, :attr:`samples` the output samples [(t_k, x_k)] of the last accepted step.

    A rejected step restarts a fresh solver from the last accepted state with max_step
    :data:`_RETRY_SHRINK` × the rejected length; once the time has passed the rejected step's
    end the cap is lifted (another fresh solver). Steps that stay inside are the solver's own,
    bit for bit.
    """

    def __init__(
        self,
        leg: Scenario,
        t0: float,
        x0: np.ndarray,
        family_minima: Callable[[float, np.ndarray], np.ndarray],
        loop: MovingLoop | None = None,
    ) -> None:
        self.leg, self.family_minima, self.loop = leg, family_minima, loop
        self.floors = outcomes.barrier_floors(leg)
        self._floors = self.floors.tolist()
        self._doubt_floors = (self.floors[1:3] + _INSIDE_DOUBT).tolist()  # EO, RO: the moving families
        self.t, self.x = t0, x0
        self.minima = family_minima(t0, x0)
        self.samples: list[tuple[float, np.ndarray]] = []
        self.solver = _solver(leg, t0, x0, loop=loop)
        self.capped_until: float | None = None  # a capped solver runs until t passes this
        self.spent_nfev = 0  # the evaluations of the solvers replaced

    @property
    def nfev(self) -> int:
        return self.spent_nfev + int(getattr(self.solver, "nfev", 0))

    @property
    def finished(self) -> bool:
        return self.solver.status == "finished"

    def _restart(self, max_step: float = np.inf) -> None:
        self.spent_nfev += int(getattr(self.solver, "nfev", 0))
        self.solver = _solver(self.leg, self.t, self.x, max_step, self.loop)

    def _minima(self, t: float, x: np.ndarray) -> np.ndarray:
        """The (5,) family minima at (t, x) (NaN for a non-finite state)."""
        # a finite x·x has no non-finite term: the cheap look at every step and sample
        if math.isfinite(x @ x) or np.all(np.isfinite(x)):
            return self.family_minima(t, x)
        return np.full(5, np.nan)

    def _inside_step(
        self, solver: integrate.OdeSolver, t: float, dense: integrate.DenseOutput | None = None
    ) -> np.ndarray | None:
        """Moving obstacles: the family minima at the first of :data:`_INSIDE_STEP` of the step
        self.t → t where a moving barrier is crossed, or None (fixed obstacles: None).
        ``dense``: the step's dense output, if already built."""
        if self.loop is None:
            return None
        history = _lsoda_history(solver)
        if history is not None:
            eo, ro = _rough_minima(*history, solver.n, self.t, t, _INSIDE_FRACTIONS, self.loop.crossing_args)
            if eo > self._doubt_floors[0] and ro > self._doubt_floors[1]:
                return None
        times = self.t + _INSIDE_FRACTIONS * (t - self.t)
        states = (solver.dense_output() if dense is None else dense)(times)
        if not self.loop.crossed(times, states, self.floors):
            return None
        return next(
            (
                m
                for m in (self._minima(float(tk), states[:, j]) for j, tk in enumerate(times))
                if not self._inside(m)
            ),
            None,
        )

    def _inside(self, minima: np.ndarray) -> bool:
        """Every family above its zero floor (:func:`mm_mujoco.outcomes.barrier_floors`; NaN is
        not above it). On floats: numpy's per-call cost is most of this check's at every step."""
        return all(map(operator.gt, minima.tolist(), self._floors))

    def step(self, sample_times: Callable[[float], list[float]]) -> Ending | None:
        """Advance by one accepted step (None) or end the run (its Ending; :attr:`t`, :attr:`x`
        stay the last accepted state). ``sample_times(t)``: the output times up to t not yet
        sampled. A step to a non-finite state is rejected as one that left D(L); where even the
        shortest one does, the run has diverged."""
        while True:
            solver = self.solver
            try:
                failure = solver.step()
            except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # BDF: NaN in its LU
                failure, solver.status = f"{type(exc).__name__}: {exc}", "failed"
            if solver.status == "failed":
                return outcomes.solver_failure(self.t, failure or "")
            t, x = solver.t, solver.y
            minima = self._minima(t, x)
            left, samples = self._left(solver, t, minima, sample_times)
            if left is None:
                self.t, self.x, self.minima, self.samples = t, x.copy(), minima, samples
                if self.capped_until is not None and t >= self.capped_until and not self.finished:
                    self.capped_until = None
                    self._restart()
                return None
            length = t - self.t
            if length < _MIN_STEP_S:
                return self._gave_up(left, length)
            self.capped_until = t if self.capped_until is None else max(self.capped_until, t)
            self._restart(_RETRY_SHRINK * length)

    def _left(
        self,
        solver: integrate.OdeSolver,
        t: float,
        minima: np.ndarray,
        sample_times: Callable[[float], list[float]],
    ) -> tuple[np.ndarray | None, list[tuple[float, np.ndarray]]]:
        """The family minima where the step self.t → t (its end's ``minima``) left D(L), None if
        it did not: at its end, then at its output samples (from the dense output), then inside it
        (:meth:`_inside_step`); and the samples [(t_k, x_k)]."""
        if not self._inside(minima):
            return minima, []
        times = sample_times(t)
        samples: list[tuple[float, np.ndarray]] = []
        dense = None
        if times:
            samples, dense = _samples(solver, times)
            for tk, xk in samples:
                at = self._minima(tk, xk)
                if not self._inside(at):
                    return at, samples
        return self._inside_step(solver, t, dense), samples

    def _gave_up(self, left: np.ndarray, length: float) -> Ending:
        """Even a step of ``length`` s from the last accepted state left D(L) (``left``: the
        family minima where it ended, NaN for a non-finite state)."""
        if np.all(np.isnan(left)):
            return Ending(
                Outcome.DIVERGED,
                f"non-finite state after t = {self.t:.6g} s (the last finite state is recorded)",
            )
        return outcomes.barrier_crossed(self.leg, left, self.t, length)


def _samples(
    solver: integrate.OdeSolver, times: list[float]
) -> tuple[list[tuple[float, np.ndarray]], integrate.DenseOutput | None]:
    """[(t_k, x_k)] at ``times`` inside the solver's last step, from its dense output, and that
    interpolant if built. LSODA's: the operations of SciPy's ``LsodaDenseOutput`` (its Nordsieck
    history up to the last order, the last column rescaled if the order is to drop, then
    yh · ((t_k − t)/h)^p), bit for bit, without building the interpolant at every step."""
    history = _lsoda_history(solver)
    if history is None:
        dense = solver.dense_output()
        return [(tk, dense(tk)) for tk in times], dense
    rwork, iwork = history
    order, h = iwork[13], rwork[11]
    yh = np.reshape(rwork[20 : 20 + (order + 1) * solver.n], (solver.n, order + 1), order="F").copy()
    if iwork[14] < order:
        yh[:, -1] *= (h / rwork[10]) ** order
    powers, t = np.arange(order + 1), solver.t
    return [(tk, np.dot(yh, ((tk - t) / h) ** powers)) for tk in times], None


def _lsoda_history(solver: integrate.OdeSolver) -> tuple[np.ndarray, np.ndarray] | None:
    """LSODA's (rwork, iwork), which hold its Nordsieck history (None for another solver)."""
    integrator = getattr(getattr(solver, "_lsoda_solver", None), "_integrator", None)
    return None if integrator is None else (integrator.rwork, integrator.iwork)


@njit(cache=True)
def _nordsieck_states(rwork, iwork, n, t, times):
    """(n, len(times)) LSODA's dense output at ``times`` from the history of its last step ending at
    t, as SciPy's ``LsodaDenseOutput`` computes it (order iwork[13], the next step rwork[11], the
    history rwork[20:] by columns, the last one rescaled if the order is to drop), summed in another
    order: equal to it up to rounding."""
    order, h = iwork[13], rwork[11]
    last = (h / rwork[10]) ** order if iwork[14] < order else 1.0
    out = np.zeros((n, times.shape[0]))
    for j in range(times.shape[0]):
        s = (times[j] - t) / h
        for k in range(order + 1):
            w = s**k * (last if k == order else 1.0)
            for i in range(n):
                out[i, j] += rwork[20 + k * n + i] * w
    return out


@njit(cache=True)
def _rough_minima(rwork, iwork, n, t0, t, fractions, crossing_args):
    """(min EO, min RO) at the ``fractions`` of the LSODA step t0 → t, on its states from the
    history (:func:`_nordsieck_states`), against the obstacles then
    (:func:`mm_mujoco.lbcs.motion.obstacle_minima_kernel` of ``crossing_args``): one compiled call
    for the inside-the-step check of every step."""
    times = t0 + fractions * (t - t0)
    return obstacle_minima_kernel(times, _nordsieck_states(rwork, iwork, n, t, times), *crossing_args)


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
    family_minima = lambda t, x: model.family_minima(avoid_args, x)  # noqa: E731
    _warm_up(model, scenario, legs, avoid_args)
    startup = time.perf_counter() - start_wall
    times = [0.0]
    states = [scenario.initial_state.copy()]

    def sample_times(t: float) -> list[float]:
        out, k = [], len(times)
        while sim.output_dt * k <= t:
            out.append(sim.output_dt * k)
            k += 1
        return out

    ending, steps = None, 0
    last = (0.0, scenario.initial_state.copy())  # the last accepted step end
    recent: deque[float] = deque(maxlen=_STUCK_STEPS + 1)  # the times of the last steps
    creep: deque[float] = deque(maxlen=_CREEP_STEPS + 1 if scenario.moving else 1)
    crawl: deque[float] = deque(maxlen=outcomes.CRAWL_STEPS + 1 if sim.max_step_rate else 1)
    while ending is None:
        loop = MovingLoop(legs.leg_scenario()) if scenario.moving else None
        leg = _LegSolver(
            legs.leg_scenario(), *last, family_minima if loop is None else loop.family_minima, loop
        )
        next_leg = False
        while ending is None and not next_leg:
            ending = leg.step(sample_times)
            if ending is not None:
                break
            t, x = leg.t, leg.x
            last = (t, x)
            recent.append(t)
            if len(recent) == recent.maxlen and t - recent[0] < _STUCK_SPAN_S:
                ending = outcomes.barrier_reached(scenario, leg.minima, t, (t - recent[0]) / _STUCK_STEPS)
            creep.append(t)
            if ending is None and loop is not None and _crept(creep):
                ending = _pinned(scenario, loop, leg, t, (t - creep[0]) / _CREEP_STEPS)
            crawl.append(t)
            if ending is None:
                ending = outcomes.crawled(crawl, sim.max_step_rate)
            for tk, xk in leg.samples:
                times.append(tk)
                states.append(xk)
            if ending is None:
                outcome = legs.rules.check(t, x, leg.minima, None if loop is None else loop.at(t)[1])
                ending, next_leg = legs.step_end(x, t, outcome)
                if ending is None and not next_leg and loop is not None:
                    next_leg = legs.replan(t, x, loop.at(t)[0])
            if ending is None and leg.finished:
                ending = Ending(Outcome.TIMEOUT, "")
            if progress is not None:
                progress(t)
        steps += leg.nfev
    if times[-1] < last[0]:
        times.append(last[0])
        states.append(last[1])
    t_arr = np.asarray(times)
    state_arr = np.asarray(states)
    u, lyap, ldot, minima, *moving = legs.signals(t_arr, state_arr)
    extra = legs.arrays(t_arr)
    if moving:  # ∂L/∂t of the obstacles' motion (docs/moving_obstacles.md)
        extra["dLdt_obstacles"] = moving[0]
    outcome, message = ending
    return Run(
        scenario=scenario,
        backend="ode",
        outcome=outcome,
        t=t_arr,
        state=state_arr,
        u=u,
        L=lyap,
        Ldot=ldot,
        minima=minima,
        wall_time_s=time.perf_counter() - start_wall,
        message=message,
        extra_arrays=extra,
        extra_summary={"solver": sim.method, "solver_steps": steps, **legs.summary()},
        startup_wall_s=startup,
    ).described()


def _crept(times: deque[float]) -> bool:
    """The last :data:`_CREEP_STEPS` steps (``times``: their ends) advanced less than
    :data:`_CREEP_SPAN_S` in all."""
    return len(times) == _CREEP_STEPS + 1 and times[-1] - times[0] < _CREEP_SPAN_S


def _pinned(scenario: Scenario, loop: MovingLoop, leg: _LegSolver, t: float, step: float) -> Ending:
    """The ending of a run whose solver crept (mean ``step`` [s]): the stuck rule's verdict on the
    family closest to zero, naming the obstacle nearest the robot and how fast it closes in."""
    outcome, message = outcomes.barrier_reached(scenario, leg.minima, t, step)
    return Ending(outcome, f"{message}; pinned: {loop.nearest(t, leg.x)}")


def _warm_up(model, scenario: Scenario, legs: Legs, avoid_args: tuple) -> None:
    """Call every compiled kernel the run uses once, at the initial state: their numba
    compilation (or cache load) is then start-up time, not simulation time."""
    args = model.kernel_args(scenario)
    x0 = np.array(scenario.initial_state)  # writable, as the solver's states (numba types them apart)
    model.rhs_kernel(x0, *args)
    model.jacobian_kernel(x0, *args)
    model.family_minima(avoid_args, x0)
    legs.warm_up()


def propagate(
    scenario: Scenario,
    state: np.ndarray,
    horizon: float,
    target: np.ndarray | None = None,
    t0: float = 0.0,
) -> np.ndarray:
    """Integrate the ideal closed loop from ``state`` at time ``t0`` for ``horizon`` seconds; the
    end state.

    Used by the fidelity comparison to re-synchronise the ODE with a measured MuJoCo state
    (``target``: the active leg's target of a guided run; default the scenario's). Moving obstacles
    are where their schedule has them from ``t0`` on.
    """
    params = scenario.params if target is None else scenario.params._replace(target=np.asarray(target, float))
    model = model_of(scenario)
    args = model.kernel_args(scenario, params)
    sim = scenario.sim
    if scenario.moving:
        loop = MovingLoop(scenario, args)
        rhs, jac = (lambda t, x: loop.rhs(t0 + t, x)), (lambda t, x: loop.jacobian(t0 + t, x))
    else:
        rhs, jac = (lambda t, x: model.rhs_kernel(x, *args)), (lambda t, x: model.jacobian_kernel(x, *args))
    result = integrate.solve_ivp(
        rhs,
        (0.0, horizon),
        np.asarray(state, dtype=float),
        method=sim.method,
        rtol=sim.rtol,
        atol=sim.atol,
        jac=jac,
    )
    if not result.success:
        return np.full_like(np.asarray(state, dtype=float), np.nan)
    return result.y[:, -1]
