"""Legs of a guided run, shared by both backends: the active target, the hand-over rule, the log.

Leg j is the paper's LbCS problem with the target p replaced by the waypoint p_j (Theorem 1
holds within each leg, so L never rises within a leg). An intermediate leg hands over when
|ee − p_j| < switch_radius (several at once if the next ones are that close too) or, with
``lookahead`` > 0, to each next waypoint in clear sight within that distance (a farther target
pulls harder: the speed the controller settles to grows with |ee − p|); a stalled intermediate
leg hands over (``on_stall: skip``) or ends the run as ``stalled`` (``stop``). The final leg
keeps the paper's target disc and at-rest rule. The backend integrates; this class decides.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import outcomes
from ..kinematics import body_centres
from ..outcomes import Ending, Outcome
from ..robot_models import model_of
from ..scenario import Scenario
from . import get_mode
from .planner import Clearance, clearance, min_clearance_along, polyline_length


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

    def __post_init__(self) -> None:
        self.rules = self.rules_type(self.leg_scenario())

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
        return self.targets[self.active]

    def leg_scenario(self, j: int | None = None) -> Scenario:
        """The scenario of leg j (default: the active one): the target moved to p_j."""
        j = self.active if j is None else j
        if j == len(self.targets) - 1:
            return self.scenario  # the final leg is the paper's problem itself
        if j not in self._leg_scenarios:
            self._leg_scenarios[j] = dataclasses.replace(self.scenario, target_center=self.targets[j])
        return self._leg_scenarios[j]

    def hand_over(self, state: np.ndarray, t: float) -> bool:
        """Advance past every intermediate waypoint within switch_radius of the end-effector,
        then (with a look-ahead) to every next waypoint in clear sight; True if any."""
        guidance = self.scenario.guidance
        ee = state[:2]
        moved = False
        while not self.is_final and math.dist(ee, self.target) < guidance.switch_radius:
            self.advance(t)
            moved = True
        while not self.is_final and self._in_sight(state, self.targets[self.active + 1]):
            self.advance(t)
            moved = True
        return moved

    def _in_sight(self, state: np.ndarray, point: np.ndarray) -> bool:
        """``point`` is within the look-ahead of the end-effector, and the straight lines to it
        from the end-effector and from the platform centre (which trails and cuts corners
        deeper) are no closer to an obstacle than the route (ee → active waypoint → point), or
        clear of the inflation altogether."""
        guidance = self.scenario.guidance
        ee = state[:2]
        if guidance.lookahead <= 0.0 or math.dist(ee, point) > guidance.lookahead:
            return False
        if self._clearance is None:
            self._clearance = clearance(self.scenario, guidance.grid)
        route = min_clearance_along(self._clearance, np.array([ee, self.target, point]))
        need = min(route, float(self.scenario.radii[0]) + guidance.margin)
        platform = body_centres(np.ascontiguousarray(state[: self.scenario.n + 3]), self.scenario.params.lengths)[0]
        return all(min_clearance_along(self._clearance, np.array([start, point])) >= need
                   for start in (ee, platform))  # fmt: skip

    def on_stall(self, t: float) -> bool:
        """An intermediate leg stalled: True if the run goes on with the next leg (``skip``)."""
        if self.is_final or self.scenario.guidance.on_stall != "skip":
            return False
        self.skipped.append(self.active)
        self.advance(t)
        return True

    def advance(self, t: float) -> None:
        """Hand over to the next leg at time t."""
        self.switch_times.append(float(t))
        self.active += 1
        self.rules = self.rules_type(self.leg_scenario())

    def step_end(self, state: np.ndarray, t: float, outcome: Outcome | None) -> tuple[Ending | None, bool]:
        """After a step ending at ``state`` that the active leg's rules (:attr:`rules`) judged
        ``outcome``: (how the run ends or None, whether a new leg starts).

        A failure ends the run whatever the leg. An intermediate leg hands over inside the switch
        radius or in sight (:meth:`hand_over`), or when it comes to rest: at its waypoint, or
        stalled under ``on_stall: skip``; stalled under ``stop`` it ends the run. The final leg
        ends as the paper's problem does.
        """
        if outcome not in (None, Outcome.REACHED, Outcome.STALLED):
            return Ending(outcome, ""), False
        if self.hand_over(state, t):
            return None, True
        if outcome is None:
            return None, False
        if self.is_final:
            return Ending(outcome, ""), False
        if outcome == Outcome.REACHED or self.on_stall(t):
            if outcome == Outcome.REACHED:
                self.advance(t)
            return None, True
        dist = math.dist(state[:2], self.target)
        return Ending(Outcome.STALLED, f"stalled in leg {self.active + 1} of {len(self.targets)}, "
                      f"{dist:.2f} m from its waypoint at t = {t:.2f} s (G/δ ≈ 0, ν ≈ 0)"), False  # fmt: skip

    def leg_of(self, t: np.ndarray) -> np.ndarray:
        """The leg active at each sample time: a sample at a switch time still belongs to the
        leg that ended there (its u was computed for that leg's target)."""
        return np.searchsorted(np.asarray(self.switch_times, dtype=float), t, side="left")

    def signals(self, t: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, ...]:
        """u, L, L̇ and the family minima per sample, each under its own leg's controller
        (so L is the active leg's: it never rises within a leg and jumps at a switch)."""
        legs = self.leg_of(t)
        if legs.max(initial=0) == 0:
            return _signals(self.leg_scenario(0), states)
        parts = [(legs == j, _signals(self.leg_scenario(int(j)), states[legs == j]))
                 for j in np.unique(legs)]  # fmt: skip
        out = [np.empty((states.shape[0],) + part.shape[1:]) for part in parts[0][1]]
        for rows, values in parts:
            for array, value in zip(out, values, strict=True):
                array[rows] = value
        return tuple(out)

    def arrays(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """``trajectory.npz`` extras of a guided run: ``target`` (T, 2), the active target."""
        if self.scenario.guidance.mode == "none":
            return {}
        return {"target": np.asarray(self.targets, dtype=float)[self.leg_of(t)]}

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
            "route_length": polyline_length(polyline),
            "planning_time_s": guidance.planning_time_s,
        }


def _signals(scenario: Scenario, states: np.ndarray) -> tuple[np.ndarray, ...]:
    """u, L, L̇, minima at the states under the scenario's own model and target."""
    model = model_of(scenario)
    return model.sample_signals(model.kernel_args(scenario), states)
