"""How a run ends: the :class:`Outcome` names, the rules both backends apply, their descriptions.

A run ends with a recorded outcome, never an exception (Theorem 1's conditions, checked per state):

- ``reached``: end-effector in the target disc and every |ν_r| < sim.speed_tol;
- ``stalled``: the same speeds and every |G_r/δ_r| < sim.stall_tol outside the target (the
  quasi-static velocity −G/δ the controller tends to is ~0: a local minimum of L), held for
  sim.stall_dwell; those two only decide when the run stops. Its ``t_final`` is when it came to
  rest (:func:`rest_index`), a time that does not move with them;
- ``collision``: a W, EO or RO avoidance function ≤ 0 (and, in MuJoCo, any physical contact);
- ``constraint_violation``: an S or U avoidance function ≤ 0, or (ODE) the solver could not stay
  inside the barrier domain D(L);
- ``timeout``: sim.t_max reached;
- ``diverged``: a non-finite state, a solver failure, or a MuJoCo warning;
- ``crawled`` (ODE, only under sim.max_step_rate > 0): the solver's last :data:`CRAWL_STEPS`
  accepted steps advanced less than CRAWL_STEPS / sim.max_step_rate seconds: a budget on the
  solver's work per simulated second, cut deterministically (not a wall clock).

A batch records two more for runs that did not finish a simulation (:data:`BATCH_FAILURES`):
``error`` (the run raised) and ``timeout_wall`` (the batch's wall-clock limit killed it).

What the ideal model (the ODE backend) can produce: within a leg L never rises (Theorem 1,
L̇ = −Σδ_r ν_r² ≤ 0), L is finite at the start of every leg (a hand-over keeps the state, whose
avoidance functions do not depend on the target) and tends to +∞ at every barrier, so in the
exact model no avoidance function ever reaches 0. The ODE therefore never ends as ``collision``:
it accepts no step that leaves D(L) (:mod:`mm_mujoco.ode`), and where its steps collapse at a
barrier (:func:`barrier_reached`) or every retried step still leaves D(L)
(:func:`barrier_crossed`) it ends as ``constraint_violation`` with the message "the solver could
not stay inside the barrier": a numerical limit of float64 and the solver, not an event of the
model. It can end as ``reached``, ``stalled``, ``timeout``, that ``constraint_violation``, and
``diverged`` (a solver failure, a non-finite state, or steps that collapsed away from every
barrier). ``collision`` (a contact, or a W/EO/RO function at 0 between the sampled controls) and
an S/U function ≤ 0 as a physical event are the MuJoCo backend's.

With moving obstacles L may rise (L̇ = −Σδ_r ν_r² + ∂L/∂t, docs/moving_obstacles.md), so the ideal
model itself can reach a barrier: there the ODE ends by the family reached, ``collision`` for W,
EO, RO and ``constraint_violation`` for S, U.
"""

from __future__ import annotations

import math
import operator
import sys
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from mm_mujoco.lbcs.potentials import FAMILIES
from mm_mujoco.robot_models import model_of
from mm_mujoco.scenario import Scenario

if sys.version_info >= (3, 11):
    from enum import StrEnum
else:  # Python 3.10: the same str-valued members (str() and format() give the value)
    from enum import Enum

    class StrEnum(str, Enum):
        def __str__(self) -> str:
            return str(self.value)


class Outcome(StrEnum):
    """The recorded end of a run (a ``str``: ``Outcome.REACHED == "reached"``)."""

    REACHED = "reached"
    STALLED = "stalled"
    COLLISION = "collision"
    CONSTRAINT_VIOLATION = "constraint_violation"
    TIMEOUT = "timeout"
    DIVERGED = "diverged"
    CRAWLED = "crawled"
    ERROR = "error"
    TIMEOUT_WALL = "timeout_wall"


RUN_OUTCOMES = (
    Outcome.REACHED,
    Outcome.STALLED,
    Outcome.COLLISION,
    Outcome.CONSTRAINT_VIOLATION,
    Outcome.TIMEOUT,
    Outcome.DIVERGED,
    Outcome.CRAWLED,
)
BATCH_FAILURES = (Outcome.ERROR, Outcome.TIMEOUT_WALL)  # a batch run that finished no simulation
ALL_OUTCOMES = RUN_OUTCOMES + BATCH_FAILURES

DESCRIPTIONS = {
    Outcome.REACHED: "end-effector in the target disc, every speed below sim.speed_tol",
    Outcome.STALLED: "at rest outside the target with G/δ ≈ 0 (a local minimum of L)",
    Outcome.COLLISION: "a wall or obstacle avoidance function ≤ 0, or a physical contact (MuJoCo)",
    Outcome.CONSTRAINT_VIOLATION: "an arm-singularity (S) or speed-limit (U) function ≤ 0, or the ODE "
    "solver could not stay inside the barrier",
    Outcome.TIMEOUT: "sim.t_max reached first",
    Outcome.DIVERGED: "non-finite state, solver failure or MuJoCo warning",
    Outcome.CRAWLED: "the ODE solver needed more than sim.max_step_rate steps per simulated second",
    Outcome.ERROR: "the run raised an exception (batch)",
    Outcome.TIMEOUT_WALL: "the batch's wall-clock limit stopped the run",
}
COLOURS = {  # matplotlib colours of the batch figures
    Outcome.REACHED: "tab:green",
    Outcome.STALLED: "tab:orange",
    Outcome.COLLISION: "tab:red",
    Outcome.CONSTRAINT_VIOLATION: "tab:purple",
    Outcome.TIMEOUT: "tab:gray",
    Outcome.DIVERGED: "black",
    Outcome.CRAWLED: "tab:olive",
    Outcome.ERROR: "tab:brown",
    Outcome.TIMEOUT_WALL: "tab:pink",
}
UNKNOWN_COLOUR = "tab:cyan"

COLLISION_FAMILIES = (0, 1, 2)  # W, EO, RO: positions in the (5,) family minima
CONSTRAINT_FAMILIES = (3, 4)  # S, U
# The MuJoCo kernel's pre-check hands a slow state to classify when max|G/δ| < this × stall_tol
# (G is evaluated at the controller's start state there, so it keeps a 100× margin).
STALL_PRECHECK_MARGIN = 100.0
ZERO_ULPS = 64.0  # a barrier within this many ulps of its terms' size has reached zero
BARRIER_NEAR = 1e-4  # a collapsed solver is reaching the barrier closest to 0 if it is this near
# [m, rad] a stalled run came to rest at the first sample after which every coordinate of its
# configuration q stays this close to where the run ends. Independent of sim.stall_tol: halving
# that moves the end by ~2e-5 (paper seeds 1, 7) and this onset by 0 samples (with 1e-3 here: by 4 and 2).
REST_DISTANCE = 1e-2
CRAWL_STEPS = 1000  # crawled: the window of accepted steps sim.max_step_rate is measured over
OUTSIDE = "the solver could not stay inside the barrier"  # the ODE's numerical constraint_violation
MOVING_NOTE = "(L may rise by ∂L/∂t: docs/moving_obstacles.md)"


class Ending(NamedTuple):
    """An outcome and the one-line message recorded with it."""

    outcome: Outcome
    message: str


def colour(outcome: str) -> str:
    """The figure colour of an outcome (a fixed one for a name this module does not know)."""
    return COLOURS.get(outcome, UNKNOWN_COLOUR)  # type: ignore[call-overload]


def is_failure(outcome: str) -> bool:
    """A batch run that did not finish a simulation (``error``, ``timeout_wall``)."""
    return outcome in BATCH_FAILURES


def at_rest(scenario: Scenario, state: np.ndarray) -> bool:
    """Every speed |ν_r| below sim.speed_tol (the pre-condition of reached and stalled)."""
    return model_of(scenario).at_rest(scenario, state)


def barrier_scales(scenario: Scenario) -> np.ndarray:
    """(5,) the size of the terms each avoidance family W, EO, RO, S, U is a difference of:
    W: positions ~ the workspace; EO: ½(Â + B̂ − 1) ~ 1; RO: ½(|p − c|² − r²) ~ r²; S: angles ~ π;
    U: ½(ν_max² − ν²)."""
    return np.array(
        [
            float(np.max(scenario.workspace)),
            1.0,
            float(np.max(scenario.radii)) ** 2,
            math.pi,
            0.5 * float(np.max(scenario.nu_max)) ** 2,
        ]
    )


def barrier_floors(scenario: Scenario) -> np.ndarray:
    """(5,) the value at or below which each family has reached zero.

    In float64 a barrier can approach 0 only to within a few ulps of its terms' size: with
    ``gains.delta: 100`` the paper run (LSODA) holds U at 8.9e-15 (1.4 ulp of ½ω0max²) while the
    solver's step collapses to 1e-12 s, and the state then turns non-finite. Within
    :data:`ZERO_ULPS` ulps of :func:`barrier_scales` the barrier is at zero.
    """
    return ZERO_ULPS * np.finfo(float).eps * barrier_scales(scenario)


def barrier_reached(scenario: Scenario, minima: np.ndarray, t: float, step: float) -> Ending:
    """ODE: the solver's steps collapsed (``step`` [s] on average) while approaching a barrier.

    Near a barrier the closed loop becomes so stiff that the solver creeps towards zero without
    ever stepping onto it (Radau with ``gains.delta: 100``: steps of 1e-10 s at U = 2.5e-6); the
    family closest to zero relative to its scale is the one being reached. The exact model never
    reaches it (module doc): ``constraint_violation`` whatever the family, never ``collision``.
    """
    relative = np.asarray(minima, dtype=float) / barrier_scales(scenario)
    f = int(np.argmin(relative))
    if relative[f] > BARRIER_NEAR:
        return Ending(Outcome.DIVERGED, f"the solver's steps collapsed to {step:.2g} s at t = {t:.6g} s")
    if scenario.moving:  # L may rise: the barrier is reached in the model itself
        return Ending(
            _family_outcome(f),
            f"avoidance function {FAMILIES[f]} → 0 ({minima[f]:.3g}) at "
            f"t = {t:.6g} s among moving obstacles {MOVING_NOTE} (the solver's steps collapsed "
            f"to {step:.2g} s)",
        )
    return Ending(
        Outcome.CONSTRAINT_VIOLATION,
        f"avoidance function {FAMILIES[f]} → 0 ({minima[f]:.3g}) at t = {t:.6g} s: {OUTSIDE} "
        f"(its steps collapsed to {step:.2g} s)",
    )


def _family_outcome(f: int) -> Outcome:
    return Outcome.COLLISION if f in COLLISION_FAMILIES else Outcome.CONSTRAINT_VIOLATION


def barrier_crossed(scenario: Scenario, minima: np.ndarray, t: float, step: float) -> Ending:
    """ODE: every retried step from the state at ``t``, down to one of ``step`` [s], left D(L):
    ``minima`` are the (5,) family minima where the last one ended. ``constraint_violation``
    whatever the family (module doc); the run ends at the last state inside."""
    fam = [FAMILIES[i] for i in range(5) if minima[i] <= barrier_floors(scenario)[i]]
    if scenario.moving:  # L may rise: the barrier is reached in the model itself
        first = next(i for i in range(5) if minima[i] <= barrier_floors(scenario)[i])
        return Ending(
            _family_outcome(first),
            f"avoidance function(s) {', '.join(fam)} ≤ 0 within {step:.2g} s "
            f"of t = {t:.6g} s among moving obstacles {MOVING_NOTE} (the last state inside is recorded)",
        )
    return Ending(
        Outcome.CONSTRAINT_VIOLATION,
        f"{OUTSIDE}: a step of {step:.2g} s from t = {t:.6g} s took avoidance function(s) "
        f"{', '.join(fam)} to ≤ 0 (the last state inside is recorded)",
    )


def classify(
    scenario: Scenario,
    state: np.ndarray,
    minima: np.ndarray,
    floors: np.ndarray | None = None,
    args: tuple | None = None,
) -> Outcome | None:
    """The outcome a state ends the run with, or None to go on (both backends).

    ``minima`` are the (5,) family minima W, EO, RO, S, U at ``state``; a family at or below its
    :func:`barrier_floors` value has reached zero (``floors``: those values, if the caller holds
    them). ``stalled`` here is the instantaneous condition; :class:`Rules` requires it to hold for
    ``sim.stall_dwell``. ``args``: the model's kernel arguments at this time (moving obstacles
    where they are now); default the scenario's.
    """
    if not math.isfinite(state @ state) and not np.all(np.isfinite(state)):  # x·x: a cheap first look
        return Outcome.DIVERGED
    floors = barrier_floors(scenario) if floors is None else floors
    if any(map(operator.le, minima.tolist(), floors.tolist())):  # on floats: asked at every solver step
        hit = minima <= floors
        return Outcome.COLLISION if hit[_COLLISION_INDEX].any() else Outcome.CONSTRAINT_VIOLATION
    if not at_rest(scenario, state):
        return None
    if math.hypot(*(state[:2] - scenario.target_center)) <= scenario.target_radius:
        return Outcome.REACHED
    model = model_of(scenario)  # its rule: |G/δ| small (the car: and φ̇, σ̇ at rest)
    if model.stalled(scenario, model.kernel_args(scenario) if args is None else args, state):
        return Outcome.STALLED
    return None


_COLLISION_INDEX = np.array(COLLISION_FAMILIES)  # every family is W, EO, RO (collision) or S, U


class Rules:
    """The outcome rules of one run, with their memory: since when the stall condition has held.

    ``check(t, state, minima)`` is :func:`classify` except that ``stalled`` is returned only once
    the condition has held without a break for ``sim.stall_dwell`` seconds; the caller must pass
    every state it checks, in time order (a state not passed breaks the hold: ``interrupt()``).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.dwell = scenario.sim.stall_dwell
        self.stall_since: float | None = None
        self.floors = barrier_floors(scenario)  # the same at every check (checked per solver step)
        self._floors = self.floors.tolist()
        self._at_rest = model_of(scenario).at_rest

    def _moving_on(self, state: np.ndarray, minima: np.ndarray) -> bool:
        """:func:`classify` would say None before its at-rest rules: a finite state, every family
        above its floor, not at rest (the common case at every solver step, on floats)."""
        return (
            math.isfinite(state @ state)
            and all(map(operator.gt, minima.tolist(), self._floors))
            and not self._at_rest(self.scenario, state)
        )

    def check(
        self, t: float, state: np.ndarray, minima: np.ndarray, args: tuple | None = None
    ) -> Outcome | None:
        outcome = (
            None
            if self._moving_on(state, minima)
            else classify(self.scenario, state, minima, self.floors, args)
        )
        if outcome != Outcome.STALLED:
            self.stall_since = None
            return outcome
        if self.stall_since is None:
            self.stall_since = t
        return outcome if t - self.stall_since >= self.dwell else None

    def interrupt(self) -> None:
        """A state that was not checked (it could not end the run): the stall hold breaks."""
        self.stall_since = None


def rest_index(scenario: Scenario, states: np.ndarray, start: int = 0) -> int:
    """The sample a run came to rest at: the first one from ``start`` on after which every
    configuration coordinate q = (x, y, θ0..θn) stays within :data:`REST_DISTANCE` of its value
    at the last sample.

    A stall settles exponentially (the links with time constant g/δ ≈ 26 s), so any threshold on
    a decaying quantity moves with the threshold; this one compares positions with where the run
    ends, which the stop rule (sim.stall_tol, sim.stall_dwell) moves by far less than the distance.
    """
    q = np.asarray(states)[start:, : scenario.n + 3]
    away = np.nonzero(np.max(np.abs(q - q[-1]), axis=1) > REST_DISTANCE)[0]
    return start + (int(away[-1]) + 1 if away.size else 0)


def final_time(
    outcome: str, scenario: Scenario, t: np.ndarray, states: np.ndarray, switch_times: Sequence[float] = ()
) -> float:
    """A run's ``t_final``: its last sample, or for a stall the time it came to rest
    (:func:`rest_index` over the samples of the last leg: from a guided run's last hand-over)."""
    t = np.asarray(t)
    if t.size == 0:
        return 0.0
    if outcome != Outcome.STALLED:
        return float(t[-1])
    start = int(np.searchsorted(t, switch_times[-1], side="left")) if len(switch_times) else 0
    return float(t[rest_index(scenario, states, start)])


def describe(
    outcome: str,
    scenario: Scenario,
    state: np.ndarray,
    minima: np.ndarray,
    t: float,
    t_rest: float | None = None,
) -> str:
    """A one-line description of how a run ended (both backends); ``t`` is when it stopped,
    ``t_rest`` when a stalled one came to rest (:func:`final_time`)."""
    dist = math.hypot(*(state[:2] - scenario.target_center))
    if outcome == Outcome.REACHED:
        return f"end-effector in the target at t = {t:.2f} s"
    if outcome == Outcome.STALLED:
        rest = "" if t_rest is None else f"at rest since t = {t_rest:.2f} s, "
        return f"stalled {dist:.2f} m from the target, {rest}stopped at t = {t:.2f} s (G/δ ≈ 0, ν ≈ 0)"
    if outcome == Outcome.TIMEOUT:
        return f"t_max = {t:.1f} s reached {dist:.2f} m from the target"
    if outcome in (Outcome.COLLISION, Outcome.CONSTRAINT_VIOLATION):
        fam = [FAMILIES[i] for i in range(5) if minima[i] <= barrier_floors(scenario)[i]]
        return f"avoidance function(s) {', '.join(fam)} ≤ 0 at t = {t:.3f} s"
    return f"non-finite state at t = {t:.3g} s"


# ---------------------------------------------------------------- rules of one backend
def solver_failure(t: float, detail: str) -> Ending:
    """ODE: the stiff solver gave up."""
    return Ending(Outcome.DIVERGED, f"solver failed at t = {t:.4g}: {detail}")


def crawled(times: Sequence[float], rate: float) -> Ending | None:
    """ODE, sim.max_step_rate = ``rate`` > 0: ``times``, the ends of the last accepted steps
    (:data:`CRAWL_STEPS` + 1 of them), advanced less than CRAWL_STEPS / rate s; else None."""
    if len(times) <= CRAWL_STEPS or times[-1] - times[0] >= CRAWL_STEPS / rate:
        return None
    return Ending(
        Outcome.CRAWLED,
        f"the solver crawled: its last {CRAWL_STEPS} steps advanced {times[-1] - times[0]:.3g} s by "
        f"t = {times[-1]:.6g} s (sim.max_step_rate {rate:g}/s allows {CRAWL_STEPS / rate:.3g} s)",
    )


def contact(pairs: Sequence[str], t: float) -> Ending:
    """MuJoCo: any physical robot–obstacle or robot–wall contact is a collision."""
    return Ending(Outcome.COLLISION, f"contact {', '.join(pairs)} at t = {t:.3f} s")


def mujoco_warning(warnings: Sequence[str], t: float) -> Ending:
    """MuJoCo: a simulator warning (it resets mjData) ends the run as diverged."""
    return Ending(Outcome.DIVERGED, f"MuJoCo warning at t = {t:.4g} s: {', '.join(warnings)}")


def non_finite(t: float) -> Ending:
    """MuJoCo: a non-finite state read from mjData."""
    return Ending(Outcome.DIVERGED, f"non-finite state at t = {t:.4g} s")
