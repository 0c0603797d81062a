"""Legs of a guided run, shared by both backends: the active target, the hand-over rule, the log.

Leg j is the paper's LbCS problem with the target p replaced by the waypoint p_j (Theorem 1
holds within each leg, so L never rises within a leg). An intermediate leg hands over when
|ee − p_j| < switch_radius (several at once if the next ones are that close too) or, with
``lookahead`` > 0, to each next waypoint in clear sight within that distance (a farther target
pulls harder: the speed the controller settles to grows with |ee − p|); a stalled intermediate
leg hands over (``on_stall: skip``), ends the run as ``stalled`` (``stop``), or (``detour``)
hands over to a detour point in clear sight ahead of or behind the platform and then retries its
waypoint (a car cannot yaw at rest: a waypoint abeam of a stopped car holds it forever, G = Bᵀ∇L
asking only for a yaw rate; driving to a point ahead turns it). With ``patience`` > 0 an
intermediate leg whose distance to its waypoint has not set a new low (by PROGRESS_TOL) for that
long counts as stalled too (such a car is never at rest by the stall rule's measure). Each leg,
detours included, is the paper's problem with a fixed target. With ``pull`` > 1 an intermediate
leg drives as fast as the paper's target would make it from where the leg begins: the δ of v0 is
divided by |ee − p|/|ee − p_j| there (at most ``pull``), fixed for the leg, so Theorem 1 (any
δ > 0) still holds within it. The final leg keeps the paper's target disc, δ and at-rest rule;
with ``final_patience`` > 0, a final leg that stalls or makes no progress that long hands over
to a detour point (``final_recovery: detour``), to the waypoints of a route planned afresh
from where it is (``replan``), or (``reapproach``) to a point straight behind the platform, a
route to a run-up point on a clear line in and a staging point on it, then to the target again,
at most ``final_retries`` times: a re-approach from elsewhere, each a leg with a fixed target,
arrival judged as the paper's.
The backend integrates; this class decides.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mm_mujoco import outcomes
from mm_mujoco.guidance import evade, get_mode
from mm_mujoco.guidance.planner import (
    Clearance,
    NoRouteError,
    RouteSearch,
    clearance,
    min_clearance_along,
    min_clearances_along,
    plan_route,
    polyline_length,
    resample,
    sample_count,
    sight_check,
    sight_clearances,
)
from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.outcomes import Ending, Outcome
from mm_mujoco.robot_models import model_of
from mm_mujoco.scenario import Scenario

# [m] an intermediate leg makes progress when |ee − p_j| falls this far below its lowest so far
PROGRESS_TOL = 0.05
# bearings [rad] of the detour candidates from the platform heading: ahead first, then behind
DETOUR_BEARINGS = tuple(math.radians(a) for a in (0, 30, -30, 60, -60, 180, 150, -150, 120, -120))
# bearings [rad] from the target of the re-approach lines tried (every 15°), and the fractions of
# The look-ahead's clearance of a sampled line moves by at most the shift of its start plus this many
# grid cells (samples ≤ ½ cell apart: ¼; the cell read holds the point: √2, the grid 1-Lipschitz), so a
# next waypoint out of sight stays so until the body has moved half the margin it was hidden by.
SIGHT_CELLS = 0.25 + math.sqrt(2.0)
SIGHT_SLACK = 1e-6  # [m] the grid's and the samples' rounding, many times over
_EPS = float(np.finfo(float).eps)
# the standoff tried along each (a target near a wall has room only for a shorter run-in)
APPROACH_BEARINGS = tuple(math.radians(a) for a in range(0, 360, 15))
APPROACH_SCALES = (1.0, 0.6)
# [rad] a later re-approach of the same run comes from at least this far round from an earlier one
APPROACH_SEPARATION = math.radians(45)


@dataclass
class Legs:
    """The legs of one run and what happened at their ends (mutable, one per run)."""

    scenario: Scenario
    targets: np.ndarray  # (K, 2), the last one the target
    active: int = 0
    switch_times: list[float] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    _leg_scenarios: dict[int, Scenario] = field(default_factory=dict, repr=False)
    _clearance: Clearance | None = field(default=None, repr=False)
    rules_type: type[outcomes.Rules] = outcomes.Rules
    rules: outcomes.Rules = field(init=False, repr=False)
    no_progress: list[int] = field(default_factory=list)  # legs ended by the patience rule
    detours: list[int] = field(default_factory=list)  # legs whose target is a detour point
    final_recoveries: list[int] = field(default_factory=list)  # final legs that tried a re-approach
    aims: list[np.ndarray] = field(init=False, repr=False)  # the controller target of each leg begun
    pulls: list[float] = field(init=False, repr=False)  # each leg's divisor of the drive's δ (:meth:`_pull`)
    _best: tuple[float, float] = field(default=(math.inf, 0.0), repr=False)  # lowest |ee − p_j|, since when
    _view: tuple = field(default=(), repr=False)  # the active leg as the per-step rules read it
    replans: list[float] = field(default_factory=list)  # when the route was replanned (guidance.replan)
    reapproach_legs: list[int] = field(default_factory=list)  # legs to a back-off, run-up or staging point
    _approaches: list[float] = field(default_factory=list, repr=False)  # bearings of the re-approaches
    _hidden: tuple = field(default=(), repr=False)  # the last look-ahead that failed (:meth:`_still_hidden`)
    _tail: tuple = field(default=(), repr=False)  # the look-ahead's waypoint, next one, samples between
    _still: tuple = field(default=(), repr=False)  # (leg key, q, slack) of the last hand-over that found none
    evade_legs: list[int] = field(default_factory=list)  # legs to an evasion point (guidance.evade)
    evasions: list[dict[str, Any]] = field(default_factory=list)  # each evasion: when, from what
    evade_due: float = 0.0  # [s] the next evasion check (guidance.evade.every)

    def __post_init__(self) -> None:
        self.aims = [self._aim(self.scenario.initial_state)]
        self.pulls = [self._pull(self.scenario.initial_state)]
        self.rules = self.rules_type(self.leg_scenario())

    def _aim(self, state: np.ndarray) -> np.ndarray:
        """The controller target of the active leg begun at ``state``: an intermediate waypoint
        moved up to ``stretch`` further along the line from the end-effector through it, so the
        pull stays strong up to the hand-over (the speed the controller settles to grows with
        |ee − p|). The longest of stretch, stretch/2, stretch/4 whose point is inside the workspace
        and in clear sight as a look-ahead's must be (:meth:`_clear_lines`), else the waypoint
        itself (always for the final leg and a re-approach's own points). Fixed for the leg: each
        leg stays the paper's problem with a constant target (Theorem 1)."""
        stretch, point = self.scenario.guidance.stretch, self.targets[self.active]
        away = point - state[:2]
        norm = float(np.hypot(*away))
        own = self.active in self.reapproach_legs or self.active in self.evade_legs
        if self.is_final or stretch <= 0.0 or norm < 1e-9 or own:
            return np.array(point, dtype=float)
        need = min(min_clearance_along(self._grid(), np.array([state[:2], point])), self._inflation)
        for length in (stretch, stretch / 2, stretch / 4):
            aim = point + length * away / norm
            inside = np.all(aim > 0) and np.all(aim < self.scenario.workspace)
            if inside and self._clear_lines(state, aim, need):
                return aim
        return np.array(point, dtype=float)

    def _pull(self, state: np.ndarray) -> float:
        """The divisor of the drive's δ in the active leg begun at ``state`` (its aim already
        chosen): |ee − p| / |ee − aim| clipped to [1, ``pull``], 1 for the final leg. v0 settles
        to −G_1/δ_1 (δ = 500 damps in ms), and G grows with the distance to the target: the
        paper's controller drives fast far from p, a leg slows as |ee − p_j| shrinks."""
        most = self.scenario.guidance.pull
        if self.active in self.evade_legs:
            settings = self.scenario.guidance.evade
            return evade.leg_pull(self.scenario, state, settings.pull)  # type: ignore[union-attr]  # set: it made the leg
        if self.is_final or most <= 1.0:
            return 1.0
        ee = state[:2]
        near = math.dist(ee, self.aims[self.active])
        far = math.dist(ee, self.scenario.target_center)
        return 1.0 if near < 1e-9 else min(most, max(1.0, far / near))

    @property
    def pull(self) -> float:
        """The active leg's divisor of the drive's δ (1: the paper's δ)."""
        return self.pulls[self.active]

    def _leg(self) -> tuple:
        """(final, waypoint as floats, waypoint, aim − waypoint, the same as floats) of the active
        leg: what the rules checked at every solver step read, computed once per leg (a hand-over
        or a detour inserted changes the key)."""
        key = (self.active, len(self.targets))
        if not self._view or self._view[0] != key:
            point = self.targets[self.active]
            ahead = self.aims[self.active] - point
            self._view = (key, self.is_final, point.tolist(), point, ahead, ahead.tolist())
        return self._view[1:]

    def _passed(self, ee: np.ndarray) -> bool:
        """With a stretched target: the end-effector has passed the active waypoint (it is
        beyond the line through the waypoint square to the leg's aim)."""
        final, at, point, ahead, ahead_floats = self._leg()
        if self.scenario.guidance.stretch <= 0.0 or final:
            return False
        # on floats first: numpy's dot of these differences has the same sign wherever the sum is
        # clear of its rounding (a few ulps of the terms); at the line itself numpy decides
        x, y = ee.tolist()
        terms = ((x - at[0]) * ahead_floats[0], (y - at[1]) * ahead_floats[1])
        dot = terms[0] + terms[1]
        if abs(dot) > 8.0 * _EPS * (abs(terms[0]) + abs(terms[1])):
            return dot > 0.0
        return float(np.dot(ee - point, ahead)) > 0.0

    @classmethod
    def of(cls, scenario: Scenario, rules_type: type[outcomes.Rules] = outcomes.Rules) -> Legs:
        """The legs of a run; ``rules_type`` holds the outcome rules of each leg in turn (the
        active leg's is :attr:`rules`, fresh at every hand-over)."""
        return cls(scenario, get_mode(scenario.guidance.mode).leg_targets(scenario), rules_type=rules_type)

    @property
    def is_final(self) -> bool:
        return self.active == len(self.targets) - 1

    @property
    def target(self) -> np.ndarray:
        """The active leg's controller target: its waypoint, or with ``stretch`` > 0 a point
        that far beyond it (:meth:`_aim`)."""
        return self.aims[self.active]

    @property
    def waypoint(self) -> np.ndarray:
        """The active leg's waypoint (what the hand-over rules measure against)."""
        return self.targets[self.active]

    def leg_scenario(self, j: int | None = None) -> Scenario:
        """The scenario of leg j (default: the active one): the target moved to its aim, the
        drive's δ divided by its pull (:func:`drive_delta`)."""
        j = self.active if j is None else j
        if j == len(self.targets) - 1:
            return self.scenario  # the final leg is the paper's problem itself
        if j not in self._leg_scenarios:
            delta = drive_delta(self.scenario.delta, self.pulls[j])
            self._leg_scenarios[j] = dataclasses.replace(
                self.scenario, target_center=self.aims[j], delta=delta
            )
        return self._leg_scenarios[j]

    def hand_over(self, state: np.ndarray, t: float) -> bool:
        """Advance past every intermediate waypoint within switch_radius of the end-effector,
        then (with a look-ahead) to every next waypoint in clear sight; True if any. Where it
        found none, it finds none again until the configuration has moved (:meth:`_shift`) by
        the least of the margins it found none by (:meth:`_slack`)."""
        q = state[: self._q_size].tolist()
        still = self._still
        if still and still[0] == (self.active, len(self.targets)) and self._shift(q, still[1]) < still[2]:
            return False
        moved = self._hand_over(state, t)
        self._still = () if moved else ((self.active, len(self.targets)), q, self._slack(q))
        return moved

    def _hand_over(self, state: np.ndarray, t: float) -> bool:
        guidance = self.scenario.guidance
        ee = state[:2]
        # math.dist on floats: the same value as on the arrays, without numpy's per-call cost
        at = ee.tolist()
        moved = False
        while True:
            final, point = self._leg()[:2]
            # an evasion leg has no switch radius: :meth:`evade` resumes the route from it
            near = self.active not in self.evade_legs and math.dist(at, point) < guidance.switch_radius
            if final or not (near or self._passed(ee)):
                break
            self.advance(t, state)
            moved = True
        # a detour leg looks no further: its next target is the waypoint the car could not turn to;
        # nor does a re-approach's run-up or staging leg: the line in is what it is for
        while (
            not self.is_final
            and self.active not in self.detours
            and self.active not in self.reapproach_legs
            and self.active not in self.evade_legs
            and self._in_sight(state, self.targets[self.active + 1])
        ):
            self.advance(t, state)
            moved = True
        return moved

    def _in_sight(self, state: np.ndarray, point: np.ndarray) -> bool:
        """``point`` is within the look-ahead of the end-effector, and the straight lines to it
        from the end-effector and from the platform centre (which trails and cuts corners
        deeper) are no closer to an obstacle than the route (ee → active waypoint → point), or
        clear of the inflation altogether."""
        guidance = self.scenario.guidance
        ee, to = state[:2].tolist(), point.tolist()
        if guidance.lookahead <= 0.0 or math.dist(ee, to) > guidance.lookahead:
            return False
        q, waypoint = state[: self._q_size].tolist(), self._leg()[1]
        if self._still_hidden(q, waypoint, to):
            return False
        grid = self._grid()
        if self._tail[:2] != (waypoint, to):
            self._tail = (waypoint, to, sample_count(waypoint, to, grid.cell))
        route, *clear, px, py, counted = sight_check(  # type: ignore[call-arg]
            grid.distance, grid.cell, state, self._lengths, *waypoint, *to, self._tail[2]
        )
        if not counted:  # a count at an integer's edge: as math.dist has it
            pairs = ((ee, waypoint), (waypoint, to), (ee, to), ((px, py), to))
            counts = tuple(sample_count(a, b, grid.cell) for a, b in pairs)
            route, *clear = sight_clearances(  # type: ignore[call-arg]
                grid.distance, grid.cell, *ee, *waypoint, *to, px, py, counts
            )
        need = min(route, self._inflation)
        if all(c >= need for c in clear):
            return True
        margin = need - min(clear) - 2.0 * (SIGHT_CELLS * grid.cell + SIGHT_SLACK)
        self._hidden = (waypoint, to, q, margin)
        return False

    def _still_hidden(self, q: list[float], waypoint: list[float], to: list[float]) -> bool:
        """The look-ahead to ``to`` failed at an earlier configuration (``_hidden``) and must fail at
        ``q`` too: its lines' clearance rises, and the route's falls, by at most the shift of their
        starts (:meth:`_shift`) plus :data:`SIGHT_CELLS` cells each."""
        if not self._hidden or self._hidden[0] != waypoint or self._hidden[1] != to:
            return False
        return 2.0 * self._shift(q, self._hidden[2]) < self._hidden[3]

    def _shift(self, q: list[float], q0: list[float]) -> float:
        """|Δee| + Σℓ Σ|Δθ| [m] between two configurations: no farther than this has the end-effector
        or the platform centre moved (p0 = ee − ℓ0/2 e(φ0) − Σ_k≥1 ℓk e(φk), |Δe(φ)| ≤ |Δφ|)."""
        turned = sum(map(abs, map(operator.sub, q[2:], q0[2:])))
        return math.dist(q[:2], q0[:2]) + self._reach * turned

    def _slack(self, q: list[float]) -> float:
        """How far (:meth:`_shift`) the configuration q, at which no hand-over was found, must move
        before one can be: the end-effector to the switch radius, or to the line past the waypoint
        (a stretched leg), or the look-ahead into range and sight (either margin, :meth:`_in_sight`),
        less :data:`SIGHT_SLACK` for the rounding; 0 for a non-finite q."""
        final, point, _, _, ahead = self._leg()
        if final:
            return math.inf
        if not all(map(math.isfinite, q)):
            return 0.0
        guidance, ee = self.scenario.guidance, q[:2]
        slack = math.dist(ee, point) - guidance.switch_radius
        norm = math.hypot(*ahead)
        if guidance.stretch > 0.0 and norm > 0.0:
            slack = min(slack, -((ee[0] - point[0]) * ahead[0] + (ee[1] - point[1]) * ahead[1]) / norm)
        if (
            guidance.lookahead > 0.0
            and self.active not in self.detours
            and self.active not in self.reapproach_legs
        ):
            to = self.targets[self.active + 1].tolist()
            look = math.dist(ee, to) - guidance.lookahead
            if self._hidden and self._hidden[0] == point and self._hidden[1] == to:
                look = max(look, 0.5 * self._hidden[3] - self._shift(q, self._hidden[2]))
            slack = min(slack, look)
        return max(0.0, slack - SIGHT_SLACK)

    @functools.cached_property
    def _q_size(self) -> int:
        """n + 3: the configuration q = (x, y, θ0..θn) at the front of the state."""
        return self.scenario.n + 3

    @functools.cached_property
    def _lengths(self) -> np.ndarray:
        return self.scenario.params.lengths

    @functools.cached_property
    def _reach(self) -> float:
        """Σℓ [m]: no body reference point is farther from the end-effector."""
        return float(np.sum(self.scenario.params.lengths))

    def _grid(self) -> Clearance:
        """The route's clearance grid, computed on first use and kept for the run."""
        if self._clearance is None:
            self._clearance = clearance(self.scenario, self.scenario.guidance.grid)
        return self._clearance

    @functools.cached_property
    def _inflation(self) -> float:
        """r0 + margin [m] (asked at every solver step by the look-ahead)."""
        return float(self.scenario.radii[0]) + self.scenario.guidance.margin

    def _starts(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The end-effector and the platform centre (which trails and cuts corners deeper)."""
        q = np.ascontiguousarray(state[: self.scenario.n + 3])
        return state[:2], body_centres(q, self.scenario.params.lengths)[0]

    def _clear_lines(self, state: np.ndarray, point: np.ndarray, need: float) -> bool:
        """The straight lines to ``point`` from the end-effector and from the platform centre
        keep at least ``need`` of clearance."""
        to = point.tolist()
        lines = [[start.tolist(), to] for start in self._starts(state)]
        return all(c >= need for c in min_clearances_along(self._grid(), lines))

    def _detour_point(self, state: np.ndarray) -> np.ndarray | None:
        """Of the points 2·switch_radius from the end-effector at DETOUR_BEARINGS from the
        platform heading θ0, inside the workspace with both lines to them no closer to an
        obstacle than the robot is now or clear of the inflation (a robot stalled near an
        obstacle may leave it, not approach it), the one nearest the active waypoint (None if
        none is clear)."""
        reach = 2.0 * self.scenario.guidance.switch_radius
        heading = float(state[2])
        points = [
            state[:2] + reach * np.array([math.cos(heading + a), math.sin(heading + a)])
            for a in DETOUR_BEARINGS
        ]
        now = min(min_clearance_along(self._grid(), start[None]) for start in self._starts(state))
        need = min(self._inflation, now)
        clear = [
            p
            for p in points
            if np.all(p > 0) and np.all(p < self.scenario.workspace) and self._clear_lines(state, p, need)
        ]
        return min(clear, key=lambda p: math.dist(p, self.waypoint)) if clear else None

    @property
    def watches_samples(self) -> bool:
        """Whether the active leg's hand-over needs a look at every sample (a look-ahead, a
        stretched target, the patience rule), not only at the outcome rules' checks."""
        guidance = self.scenario.guidance
        return not self.is_final and max(guidance.lookahead, guidance.stretch, guidance.patience) > 0

    def out_of_patience(self, state: np.ndarray, t: float) -> bool:
        """An intermediate leg's distance to its waypoint set no new low for ``patience`` s (the
        final leg's: for ``final_patience`` s, while it has re-approaches left)."""
        guidance = self.scenario.guidance
        patience = self._final_patience() if self.is_final else guidance.patience
        if patience <= 0:
            return False
        dist = math.dist(state[:2].tolist(), self._leg()[1])
        if dist < self._best[0] - PROGRESS_TOL:
            self._best = (dist, float(t))
        return t - self._best[1] >= patience

    def on_stall(self, state: np.ndarray, t: float) -> bool:
        """An intermediate leg stalled: True if the run goes on (``skip``: with the next leg;
        ``detour``: with a detour point, then this waypoint again, or as skip when no detour point
        is clear or the stalled leg is a detour or a waypoint retried after one)."""
        mode = self.scenario.guidance.on_stall
        if self.is_final or mode == "stop":
            return False
        # one detour per waypoint: a detour leg, or a waypoint retried after one, is skipped
        detour = mode == "detour" and self.active not in self.detours and self.active - 1 not in self.detours
        point = self._detour_point(state) if detour else None
        if point is None:
            self.skipped.append(self.active)
        else:
            self._insert_detour(point)
        self.advance(t, state)
        return True

    def _insert_detour(self, point: np.ndarray) -> None:
        """Put ``point`` and then the active waypoint again after the active leg."""
        self._insert_legs(np.asarray(point, dtype=float).reshape(1, 2))
        self.detours.append(self.active + 1)

    def _insert_legs(self, points: np.ndarray) -> None:
        """Put the legs to ``points`` (k, 2) and then the active waypoint again after the active leg
        (legs already run keep their indices, so :meth:`leg_of` still maps every past sample to its
        target)."""
        j = self.active
        self.targets = np.vstack([self.targets[: j + 1], points, self.targets[j:]])
        self._leg_scenarios = {k: v for k, v in self._leg_scenarios.items() if k <= j}
        shift = len(points) + 1  # a re-approach's legs still ahead move down with the rest
        self.reapproach_legs = [k + shift if k > j else k for k in self.reapproach_legs]

    def advance(self, t: float, state: np.ndarray) -> None:
        """Hand over to the next leg at time t, at ``state``."""
        self.switch_times.append(float(t))
        self.active += 1
        self.aims.append(self._aim(state))
        self.pulls.append(self._pull(state))
        self.rules = self.rules_type(self.leg_scenario())
        self._best = (math.inf, float(t))

    def step_end(self, state: np.ndarray, t: float, outcome: Outcome | None) -> tuple[Ending | None, bool]:
        """After a step ending at ``state`` that the active leg's rules (:attr:`rules`) judged
        ``outcome``: (how the run ends or None, whether a new leg starts).

        A failure ends the run whatever the leg. An intermediate leg hands over inside the switch
        radius or in sight (:meth:`hand_over`), or when it comes to rest: at its waypoint, or
        stalled under ``on_stall: skip``; stalled under ``stop`` it ends the run. Out of patience
        (:meth:`out_of_patience`) counts as stalled. The final leg ends as the paper's problem does.
        """
        if outcome not in (None, Outcome.REACHED, Outcome.STALLED):
            return Ending(outcome, ""), False
        if self.hand_over(state, t):
            return None, True
        if outcome is None and self.out_of_patience(state, t):
            return self._no_progress(state, t)
        if outcome is None:
            return None, False
        if self.is_final:
            if outcome == Outcome.STALLED and self._reapproach(state, t):
                return None, True
            return Ending(outcome, ""), False
        if outcome == Outcome.REACHED or self.on_stall(state, t):
            if outcome == Outcome.REACHED:
                self.advance(t, state)
            return None, True
        dist = math.dist(state[:2], self.waypoint)
        return Ending(
            Outcome.STALLED,
            f"stalled in leg {self.active + 1} of {len(self.targets)}, "
            f"{dist:.2f} m from its waypoint at t = {t:.2f} s (G/δ ≈ 0, ν ≈ 0)",
        ), False

    def _final_patience(self) -> float:
        """The final leg's patience: ``final_patience`` while re-approaches are left, else 0."""
        guidance = self.scenario.guidance
        return guidance.final_patience if len(self.final_recoveries) < guidance.final_retries else 0.0

    def _reapproach(self, state: np.ndarray, t: float) -> bool:
        """The final leg stalled or made no progress (``final_patience`` > 0, tries left): True if
        it hands over to a detour point (:meth:`_detour_point`, nearest the target) and then the
        target again, a new final leg with the paper's target, δ and at-rest rule. With no clear
        point the try is spent and the final leg goes on."""
        if self._final_patience() <= 0:
            return False
        self.final_recoveries.append(self.active)
        if self.scenario.guidance.final_recovery == "reapproach":
            points, marked = self._reapproach_points(state)
            if points is not None:
                self._insert_legs(points)
                self.reapproach_legs.extend(self.active + 1 + k for k in marked)
                self.advance(t, state)
                return True
        if self.scenario.guidance.final_recovery == "replan":
            points = self._replan(state)
            if points is not None and len(points):
                self._insert_legs(points)
                self.advance(t, state)
                return True
        point = self._detour_point(state)  # detour, and the others where they found no points
        if point is None:
            self._best = (math.dist(state[:2].tolist(), self.waypoint.tolist()), float(t))
            return False
        self._insert_detour(point)
        self.advance(t, state)
        return True

    def _replan(self, state: np.ndarray) -> np.ndarray | None:
        """The intermediate waypoints (k, 2) of a route planned afresh from the end-effector at
        ``state`` to the target (the planner's rules, :func:`~mm_mujoco.guidance.planner.plan_route`),
        None when free space does not connect them."""
        start = dataclasses.replace(self.scenario, initial_state=np.asarray(state, dtype=float))
        try:
            route = plan_route(start, self.scenario.guidance)
        except NoRouteError:
            return None
        return route.waypoints[:-1]

    def approach_geometry(self) -> tuple[float, float, float]:
        """(standoff, run-up, reach) [m] of a re-approach: the staging point S where the new final
        leg begins is the robot's length ℓ0 + Σℓk plus ``switch_radius`` from the target, the run-up
        point R 2·``switch_radius`` further out on the same line, and the platform's path in is
        checked up to Σℓk + ℓ0/2 from the target (its centre with the arm stretched to it)."""
        lengths = self.scenario.lengths
        radius = self.scenario.guidance.switch_radius
        arm = float(np.sum(lengths[1:]))
        return arm + float(lengths[0]) + radius, 2.0 * radius, arm + float(lengths[0]) / 2.0

    def _reapproach_points(self, state: np.ndarray) -> tuple[np.ndarray | None, list[int]]:
        """The targets (k, 2) of a re-approach and which of them look no further: a back-off point
        B straight behind the platform (:meth:`_back_off`), a route planned on the grid from B (or
        the end-effector) to the run-up point R of a line in (:func:`approach_lines`; its
        waypoints, R the last), then the staging point S: the new final leg starts at S with the
        platform lined up on R → S → p. Of the reachable lines at least APPROACH_SEPARATION round
        from an earlier re-approach's: the cheapest (:meth:`_approach_cost`) clear of the
        inflation, else the widest clear of r0. (None, []) when there is none."""
        standoff, runup, reach = self.approach_geometry()
        lines = [
            line
            for line in approach_lines(
                self._grid(), self.targets[-1], standoff, runup, reach, self.scenario.workspace
            )
            if all(_angle_between(line.bearing, b) >= APPROACH_SEPARATION for b in self._approaches)
        ]
        guidance = self.scenario.guidance
        back = self._back_off(state)
        start = state[:2] if back is None else back
        search = RouteSearch(self.scenario, guidance, start)
        costs = [(self._approach_cost(search, line), i) for i, line in enumerate(lines)]
        reachable = [
            (c, i) for c, i in costs if math.isfinite(c) and lines[i].clearance >= self.scenario.radii[0]
        ]
        if not reachable:
            return None, []
        wide = [(c, i) for c, i in reachable if lines[i].clearance >= self._inflation]
        line = lines[min(wide)[1] if wide else max(reachable, key=lambda ci: lines[ci[1]].clearance)[1]]
        self._approaches.append(line.bearing)
        route = resample(search.path_to(line.runup), guidance.spacing)
        points = np.vstack([route, line.staging[None]])
        if back is not None:
            points = np.vstack([back[None], points])
        marked = [len(points) - 2, len(points) - 1]  # R and S
        return points, ([0] if back is not None else []) + marked

    def _back_off(self, state: np.ndarray) -> np.ndarray | None:
        """The end-effector's target moved straight back along the platform heading θ0 by the
        robot's length ℓ0 + Σℓk (past the platform centre: no folding of the arm reaches it, the
        platform has to reverse), else by 2·``switch_radius``, where the platform centre's line
        back by as much keeps its protective radius r0 clear on the grid (or as much as it has now,
        if less): a platform pinned against an obstacle reverses out, it cannot side-step; the arm
        finds its own way, its avoidance functions keep it clear. None where neither is clear."""
        ee, centre = self._starts(state)
        back = -np.array([math.cos(float(state[2])), math.sin(float(state[2]))])
        need = min(float(self.scenario.radii[0]), min_clearance_along(self._grid(), centre[None]))
        for length in (float(np.sum(self.scenario.lengths)), 2.0 * self.scenario.guidance.switch_radius):
            move = length * back
            point = ee + move
            inside = all(
                np.all(p > 0) and np.all(p < self.scenario.workspace) for p in (point, centre + move)
            )
            if inside and min_clearance_along(self._grid(), np.array([centre, centre + move])) >= need:
                return point
        return None

    def _approach_cost(self, search: RouteSearch, line: Approach) -> float:
        """Route cost to the run-up point plus the turn [rad] from the route's last heading onto
        the line in, times the line's length (a U-turn at R costs about a loop)."""
        cost = search.cost_to(line.runup)
        if not math.isfinite(cost):
            return cost
        path = search.path_to(line.runup)
        back = path[max(0, len(path) - 1 - int(self.scenario.guidance.spacing / search.cell))]
        arrival = line.runup - back
        inward = line.staging - line.runup
        if float(np.hypot(*arrival)) < 1e-9:
            return cost
        turn = _angle_between(math.atan2(arrival[1], arrival[0]), math.atan2(inward[1], inward[0]))
        return cost + turn * float(np.hypot(*(line.runup - self.targets[-1])))

    def _no_progress(self, state: np.ndarray, t: float) -> tuple[Ending | None, bool]:
        """The patience rule ended the active leg: handled as a stall (:meth:`on_stall`; the final
        leg: :meth:`_reapproach`, else it goes on)."""
        self.no_progress.append(self.active)
        if self.is_final:
            return None, self._reapproach(state, t)
        if self.on_stall(state, t):
            return None, True
        dist = math.dist(state[:2], self.waypoint)
        patience = self.scenario.guidance.patience
        return Ending(
            Outcome.STALLED,
            f"no progress in leg {self.active + 1} of {len(self.targets)} for "
            f"{patience:g} s, {dist:.2f} m from its waypoint at t = {t:.2f} s",
        ), False

    def replan(self, t: float, state: np.ndarray, pose: Any) -> bool:
        """The guidance's look at the moving obstacles after a step (both backends call it): an
        evasion first (:meth:`evade`), then with ``guidance.replan`` T > 0, every T s, the rest of
        the route planned from the end-effector around every obstacle where ``pose``
        (lbcs.motion.ObstaclePoses at t) has it, handing over to its first waypoint (a new leg).
        True if a new leg starts; no route found: keep it."""
        if self.evade(t, state):
            return True
        every = self.scenario.guidance.replan
        if every <= 0.0 or self.is_final or t < every * (len(self.replans) + 1):
            return False
        self.replans.append(float(t))
        snapshot = dataclasses.replace(
            self.scenario,
            initial_state=state,
            ellipse_center=pose.ell_center,
            rod_start=pose.rod_start,
            rod_end=pose.rod_end,
            ellipse_angle=np.arctan2(pose.ell_rotation[:, 1], pose.ell_rotation[:, 0]),
            ellipse_motion=(),
            rod_motion=(),
        )
        try:
            route = plan_route(snapshot, self.scenario.guidance)
        except NoRouteError:
            return False
        j = self.active
        self.targets = np.vstack([self.targets[: j + 1], route.waypoints])
        self._leg_scenarios = {k: v for k, v in self._leg_scenarios.items() if k <= j}
        self.advance(t, state)
        return True

    def evade(self, t: float, state: np.ndarray) -> bool:
        """With ``guidance.evade``, every ``every`` s (the first step end at or past each multiple):
        a predicted contact with a moving obstacle (:func:`~mm_mujoco.guidance.evade.threat`)
        inserts a leg to the best evasion point (:func:`~mm_mujoco.guidance.evade.evasion_point`),
        then the active waypoint again. An evasion leg has no hand-over radius: it resumes the
        route once the way on to the next target is clear over the horizon
        (:func:`~mm_mujoco.guidance.evade.resume_threat`) or it has run 2 × ``horizon`` s (or its
        target is reached, as any leg's); while blocked, a new threat where it is chains a new
        evasion in its place, and so does the threat on the way on once the end-effector is
        within the target radius of its point (there F → 0, and with it the barrier terms F·Φ of
        L), or with no better point the route resumes. True if a new leg starts."""
        settings = self.scenario.guidance.evade
        if settings is None or t < self.evade_due:
            return False
        self.evade_due = settings.every * (math.floor(t / settings.every) + 1)
        evading = self.active in self.evade_legs
        arrived, blocked = False, None
        if evading:
            on = self.targets[self.active + 1]
            blocked = evade.resume_threat(self.scenario, state, t, settings.horizon, settings.clearance, on)
            if blocked is None or t - self.switch_times[-1] >= 2.0 * settings.horizon:
                self.advance(t, state)
                return True
            # at its point F → 0 and with it every barrier term F·Φ of L: it does not wait there
            arrived = math.dist(state[:2], self.aims[self.active]) < self.scenario.target_radius
        found = evade.threat(self.scenario, state, t, settings.horizon, settings.clearance)
        if found is None and arrived:
            found = blocked
        if found is None:
            return False
        chosen = evade.evasion_point(self.scenario, self._grid(), state, t, settings.horizon, 0.0)
        if chosen is None:
            if arrived:  # nowhere better to go: back to the route, whose target is far
                self.advance(t, state)
            return arrived
        point, predicted, stay = chosen
        if evading:  # in place of the active evasion: then on to the waypoint it left
            j = self.active
            self.targets = np.vstack([self.targets[: j + 1], point[None], self.targets[j + 1 :]])
            self._leg_scenarios = {k: v for k, v in self._leg_scenarios.items() if k <= j}
            self.reapproach_legs = [k + 1 if k > j else k for k in self.reapproach_legs]
        else:
            self._insert_legs(point[None])
        self.evade_legs.append(self.active + 1)
        self.evasions.append(
            {
                "t": float(t),
                "obstacle": found.label,
                "time_to_contact": round(found.time, 3),
                "clearance": round(found.clearance, 3),
                "evaded_clearance": round(predicted, 3),
                "course_clearance": round(stay, 3),
            }
        )
        self.advance(t, state)
        return True

    def leg_of(self, t: np.ndarray) -> np.ndarray:
        """The leg active at each sample time: a sample at a switch time still belongs to the
        leg that ended there (its u was computed for that leg's target)."""
        return np.searchsorted(np.asarray(self.switch_times, dtype=float), t, side="left")

    def signals(self, t: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, ...]:
        """u, L, L̇ and the family minima per sample, each under its own leg's controller
        (so L is the active leg's: it never rises within a leg and jumps at a switch); with moving
        obstacles also ∂L/∂t, and L̇ includes it."""
        legs = self.leg_of(t)
        if legs.max(initial=0) == 0:
            return _signals(self.leg_scenario(0), states, t)
        parts = [
            (legs == j, _signals(self.leg_scenario(int(j)), states[legs == j], t[legs == j]))
            for j in np.unique(legs)
        ]
        out = [np.empty((states.shape[0],) + part.shape[1:]) for part in parts[0][1]]
        for rows, values in parts:
            for array, value in zip(out, values, strict=True):
                array[rows] = value
        return tuple(out)

    def warm_up(self) -> None:
        """Compute :meth:`signals` once at the initial state, so that its numba kernels are
        compiled (or loaded from the cache) before a run's clock starts on the simulation."""
        states = np.array(self.scenario.initial_state)[None]  # writable, as a run's
        _signals(self.leg_scenario(0), states, np.zeros(1))
        model = model_of(self.scenario)  # the family minima the outcome rules ask for from Python
        model.family_minima(model.avoidance_args(model.kernel_args(self.scenario)), states[0])

    def arrays(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """``trajectory.npz`` extras of a guided run: ``target`` (T, 2), the active target."""
        if self.scenario.guidance.mode == "none":
            return {}
        return {"target": np.asarray(self.aims, dtype=float)[self.leg_of(t)]}

    def summary(self) -> dict[str, Any]:
        """``summary.json`` keys of a guided run (empty for mode none)."""
        guidance = self.scenario.guidance
        if guidance.mode == "none":
            return {}
        # the route as the controller follows it: start, then waypoint to waypoint
        polyline = np.vstack([self.scenario.initial_state[:2], self.targets])
        return {
            "guidance": guidance.mode,
            "legs": int(len(self.targets)),
            "legs_completed": int(self.active),
            "switch_times": list(self.switch_times),
            "skipped_legs": list(self.skipped),
            "no_progress_legs": list(self.no_progress),
            "detour_legs": list(self.detours),
            "leg_pulls": [float(p) for p in self.pulls],
            **({"final_recoveries": list(self.final_recoveries)} if guidance.final_patience > 0 else {}),
            **(
                {"reapproach_legs": list(self.reapproach_legs)}
                if guidance.final_recovery == "reapproach"
                else {}
            ),
            "route_length": polyline_length(polyline),
            "planning_time_s": guidance.planning_time_s,
            **({"replan_times": list(self.replans)} if guidance.replan else {}),
            **(
                {"evade_legs": list(self.evade_legs), "evasions": list(self.evasions)}
                if guidance.evade
                else {}
            ),
        }


@dataclass(frozen=True)
class Approach:
    """A line in to the target for a re-approach: its bearing [rad] from the target, the staging
    point S, the run-up point R further out, and the least clearance [m] along R → S → in to the
    reach (where the platform drives)."""

    bearing: float
    staging: np.ndarray
    runup: np.ndarray
    clearance: float


def approach_lines(
    clear: Clearance,
    target: np.ndarray,
    standoff: float,
    runup: float,
    reach: float,
    workspace: np.ndarray,
) -> list[Approach]:
    """For each of APPROACH_BEARINGS b, e = (cos b, sin b): at the first of APPROACH_SCALES s with
    R = p + s(standoff + runup)·e and S = p + s·standoff·e inside the workspace, the line with its
    least grid clearance along R → p + min(reach, s·standoff)·e (the platform's path in, up to
    where the arm reaches p). Bearings with no scale inside are left out."""
    lines = []
    for bearing in APPROACH_BEARINGS:
        e = np.array([math.cos(bearing), math.sin(bearing)])
        for scale in APPROACH_SCALES:
            far, near = target + scale * (standoff + runup) * e, target + scale * standoff * e
            if not all(np.all(p > 0) and np.all(p < workspace) for p in (far, near)):
                continue
            end = target + min(reach, scale * standoff) * e
            least = min_clearance_along(clear, np.array([far, near, end]))
            lines.append(Approach(bearing, near, far, least))
            break
    return lines


def _angle_between(a: float, b: float) -> float:
    """The angle [rad, 0..π] between two bearings."""
    return abs((a - b + math.pi) % (2.0 * math.pi) - math.pi)


def drive_delta(delta: np.ndarray, pull: float) -> np.ndarray:
    """δ (n+2,) of a leg with this pull: the drive's δ (of v0, the first) divided by it, the yaw
    and arm δ the paper's (a faster yaw or arm start overshoots their bounds in the sampled MuJoCo
    loop); read-only, as a Scenario's."""
    if pull == 1.0:
        return delta
    leg = np.array(delta, dtype=float)
    leg[0] /= pull
    leg.setflags(write=False)
    return leg


def _signals(scenario: Scenario, states: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """u, L, L̇, minima at the states (sampled at t) under the scenario's own model and target;
    with moving obstacles (where they are at each t) also ∂L/∂t."""
    if scenario.moving:
        from mm_mujoco.robot_models.moving import MovingLoop

        return MovingLoop(scenario).signals(t, states)
    model = model_of(scenario)
    return model.sample_signals(model.kernel_args(scenario), states)
