"""The hand-over's per-step shortcuts decide as the full checks do: a look-ahead skipped as still
hidden is one a fresh look-ahead fails, and the float test of a passed waypoint has numpy's sign."""

import copy
import math

import numpy as np
import pytest
from helpers import chain_config

import mm_mujoco as mm
from mm_mujoco.config.load import bundled_config_path
from mm_mujoco.guidance.legs import Legs
from mm_mujoco.guidance.planner import min_clearances_along, sample_count, sight_check, sight_clearances
from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.ode import backend as ode


def _wall_scene(**guidance):
    """A rod wall between start and target: the next waypoints hide behind it for a while."""
    raw = chain_config(
        3,
        target={"center": [16.0, 6.0], "radius": 0.5},
        obstacles={"rods": [{"start": [10.0, 0.0], "end": [10.0, 12.0]}]},
        guidance={"mode": "route", "lookahead": 10.0, **guidance},
        sim={"t_max": 400.0},
    )
    return mm.load_scenario(raw)


@pytest.fixture(scope="module")
def watched_run():
    """A bundled guided layout (its next waypoints hide behind obstacles for much of its legs) run
    with every look-ahead also decided afresh, without the memory of the last failed one (the
    memory then put back: the run goes on as unwatched); a few hidden ones kept."""
    real_in_sight, real_still_hidden, real_hand_over = Legs._in_sight, Legs._still_hidden, Legs.hand_over
    seen = {"skipped": 0, "checked": 0, "disagreed": 0, "hidden": [], "still": 0, "steps": 0}

    def would_hand_over(legs, state):
        """The hand-over rules at ``state`` for the active leg, afresh (nothing advanced)."""
        final, point = legs._leg()[:2]
        if final:
            return False
        guidance = legs.scenario.guidance
        if math.dist(state[:2].tolist(), point) < guidance.switch_radius or legs._passed(state[:2]):
            return True
        if legs.active in legs.detours or legs.active in legs.reapproach_legs:
            return False
        memory, legs._hidden = legs._hidden, ()
        seen_now = real_in_sight(legs, state, legs.targets[legs.active + 1])
        legs._hidden = memory
        return seen_now

    def hand_over(self, state, t):
        still = self._still
        q = state[: self.scenario.n + 3].tolist()
        if still and still[0] == (self.active, len(self.targets)) and self._shift(q, still[1]) < still[2]:
            seen["still"] += 1
            seen["disagreed"] += would_hand_over(self, state)
        seen["steps"] += 1
        return real_hand_over(self, state, t)

    def still_hidden(self, q, waypoint, to):
        out = real_still_hidden(self, q, waypoint, to)
        seen["skipped"] += out
        return out

    def in_sight(self, state, point):
        out = real_in_sight(self, state, point)
        memory, self._hidden = self._hidden, ()
        seen["disagreed"] += real_in_sight(self, state, point) != out
        if self._hidden and self._hidden[3] > 0.0 and len(seen["hidden"]) < 3:
            seen["hidden"].append((copy.copy(self), state.copy(), point.copy()))
        self._hidden = memory
        seen["checked"] += 1
        return out

    scenario = mm.load_scenario(bundled_config_path("paper_guided.yaml"), seed=200)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(Legs, "_in_sight", in_sight)
        patch.setattr(Legs, "_still_hidden", still_hidden)
        patch.setattr(Legs, "hand_over", hand_over)
        run = ode.simulate(scenario)
    return run, seen


def test_no_hand_over_or_look_ahead_skipped_decides_otherwise_than_afresh(watched_run):
    run, seen = watched_run
    assert run.outcome == "reached"
    assert seen["disagreed"] == 0
    assert 0 < seen["skipped"] < seen["checked"]  # both paths taken along the run
    assert 0 < seen["still"] < seen["steps"]


def test_still_hidden_holds_only_within_its_bound_for_random_shifts(watched_run):
    _, seen = watched_run
    rng = np.random.default_rng(3)
    skipped = tried = 0
    for legs, hidden, point in seen["hidden"]:
        fresh = copy.copy(legs)
        n3 = legs.scenario.n + 3
        for scale in (0.01, 0.05, 0.2, 1.0):
            for _ in range(40):
                state = hidden.copy()
                state[:2] += rng.normal(scale=scale, size=2)
                state[2:n3] += rng.normal(scale=scale / 5, size=n3 - 2)
                tried += 1
                if legs._still_hidden(state[:n3].tolist(), legs._leg()[1], point.tolist()):
                    skipped += 1
                    fresh._hidden = ()
                    assert not fresh._in_sight(state, point)
    assert 0 < skipped < tried  # the bound admits small shifts and refuses large ones


def test_the_float_passed_test_has_the_sign_of_numpys_dot():
    legs = Legs.of(_wall_scene(stretch=2.5))
    _, at, point, ahead, _ = legs._leg()
    rng = np.random.default_rng(5)
    normal = np.array([-ahead[1], ahead[0]])
    candidates = [point + rng.normal(scale=3.0, size=2) for _ in range(300)]
    # on the line through the waypoint square to the aim, and an ulp or so either side of it
    candidates += [point + s * normal + e * ahead for s in rng.normal(size=50) for e in (0.0, 1e-16, -1e-16)]
    signs = {legs._passed(np.asarray(ee, dtype=float)) for ee in candidates}
    assert signs == {True, False}
    for ee in candidates:
        ee = np.asarray(ee, dtype=float)
        assert legs._passed(ee) == (float(np.dot(ee - point, ahead)) > 0.0)


def test_the_sight_clearances_are_those_of_the_lines_sampled_alone(watched_run):
    legs = Legs.of(watched_run[0].scenario)
    grid = legs._grid()
    rng = np.random.default_rng(9)
    for _ in range(200):
        e, w, t, p = (rng.uniform(0.0, legs.scenario.workspace).tolist() for _ in range(4))
        counts = tuple(sample_count(a, b, grid.cell) for a, b in ((e, w), (w, t), (e, t), (p, t)))
        together = sight_clearances(grid.distance, grid.cell, *e, *w, *t, *p, counts)
        assert list(together) == min_clearances_along(grid, [[e, w, t], [e, t], [p, t]])


def test_the_compiled_sight_check_counts_and_measures_as_the_python_path(watched_run):
    legs = Legs.of(watched_run[0].scenario)
    grid, lengths = legs._grid(), legs.scenario.params.lengths
    rng = np.random.default_rng(10)
    doubted = 0
    for i, state in enumerate(watched_run[0].state[::7]):
        w, t = (rng.uniform(0.0, legs.scenario.workspace) for _ in range(2))
        if i % 5 == 0:  # 2|t − ee|/cell an integer: the compiled count is doubted
            t = state[:2] + np.array([grid.cell * rng.integers(1, 40) / 2.0, 0.0])
        tail = sample_count(w.tolist(), t.tolist(), grid.cell)
        *clearances, px, py, counted = sight_check(grid.distance, grid.cell, state, lengths, *w, *t, tail)
        centre = body_centres(np.ascontiguousarray(state[: legs.scenario.n + 3]), lengths)[0]
        assert (px, py) == tuple(centre)
        ee = state[:2].tolist()
        pairs = ((ee, w.tolist()), (w.tolist(), t.tolist()), (ee, t.tolist()), ((px, py), t.tolist()))
        counts = tuple(sample_count(a, b, grid.cell) for a, b in pairs)
        if counted:
            assert clearances == list(sight_clearances(grid.distance, grid.cell, *ee, *w, *t, px, py, counts))
        doubted += not counted
    assert doubted > 0
