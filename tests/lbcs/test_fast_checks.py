"""The per-step checks of a run, compiled, against their plain-numpy definitions (exact equality:
both are evaluated in this process, so the same float operations must give the same bits)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco import outcomes
from mm_mujoco.config.load import bundled_config_path, load_yaml
from mm_mujoco.guidance.planner import Clearance, min_clearance_along, min_clearances_along
from mm_mujoco.lbcs import controller, potentials


def _numpy_min_clearance(clear: Clearance, polyline: np.ndarray) -> float:
    """The definition: the first point, then every half cell along each segment."""
    points = [polyline[:1]]
    for a, b in zip(polyline[:-1], polyline[1:], strict=True):
        count = max(1, int(math.ceil(2.0 * math.dist(a, b) / clear.cell)))
        points.append(a + (b - a) * (np.arange(1, count + 1)[:, None] / count))
    xy = np.concatenate(points)
    i = np.clip((xy[:, 1] // clear.cell).astype(int), 0, clear.distance.shape[0] - 1)
    j = np.clip((xy[:, 0] // clear.cell).astype(int), 0, clear.distance.shape[1] - 1)
    return float(clear.distance[i, j].min())


@pytest.mark.parametrize("cell", [0.25, 0.3])
def test_min_clearance_along_matches_its_definition(cell):
    rng = np.random.default_rng(7)
    distance = rng.random((int(50 / cell), int(50 / cell)))
    clear = Clearance(distance, np.zeros(distance.shape, bool), cell)
    for trial in range(600):
        polyline = rng.random((int(rng.integers(1, 4)), 2)) * 52.0 - 1.0  # some points outside the grid
        if trial % 2:
            polyline = np.round(polyline / cell) * cell  # on cell edges: floor division's corner cases
        assert min_clearance_along(clear, polyline) == _numpy_min_clearance(clear, polyline)


def test_min_clearances_along_is_min_clearance_along_of_each():
    rng = np.random.default_rng(11)
    distance = rng.random((200, 200))
    clear = Clearance(distance, np.zeros(distance.shape, bool), 0.25)
    for _ in range(300):
        polylines = [
            rng.random((int(rng.integers(1, 4)), 2)) * 52.0 - 1.0 for _ in range(int(rng.integers(1, 4)))
        ]
        got = min_clearances_along(clear, [p.tolist() for p in polylines])
        assert got == [min_clearance_along(clear, p) for p in polylines]


def _states(scenario, count=20):
    rng = np.random.default_rng(3)
    base = scenario.initial_state
    return base + rng.normal(scale=0.3, size=(count, base.size))


@pytest.mark.parametrize("obstacles", [{"random": {"seed": 0, "ellipses": 20, "rods": 20}}, {}])
def test_state_minima_matches_minima_of(obstacles):
    raw = load_yaml(bundled_config_path())
    raw["obstacles"] = obstacles  # {}: EO and RO are empty families (+inf)
    scenario = mm.load_scenario(raw)
    args = potentials.family_minima_kernel_args(scenario.params)
    states = _states(scenario)
    states[3, 0] = np.nan
    for state in states:
        expected = potentials.minima_of(potentials._avoidance_kernel(state, *args))
        np.testing.assert_array_equal(potentials.state_minima(args, state), expected)
    if not obstacles:
        assert np.isinf(potentials.state_minima(args, states[0])[1:3]).all()


def test_sample_signals_match_the_per_state_kernels():
    scenario = mm.load_scenario()
    params = scenario.params
    states = _states(scenario)
    u, lyap, ldot, minima = controller.sample_signals(params, states)
    args = potentials.family_minima_kernel_args(params)
    for i, state in enumerate(states):
        out = controller.evaluate(params, state)
        np.testing.assert_array_equal(u[i], out.u)
        assert (lyap[i], ldot[i]) == (out.L, out.Ldot)
        np.testing.assert_array_equal(
            minima[i], potentials.minima_of(potentials._avoidance_kernel(state, *args))
        )


def test_rules_with_held_floors_judge_as_classify():
    scenario = mm.load_scenario()
    rules = outcomes.Rules(scenario)
    floors = outcomes.barrier_floors(scenario)
    cases = [
        np.array([1.0, 1.0, 1.0, 1.0, 1.0]),
        floors * np.array([1, 2, 2, 2, 2]),
        floors * np.array([2, 2, 2, 1, 2]),
        np.array([np.nan, 1, 1, 1, 1]),
    ]
    state = scenario.initial_state
    judged = [rules.check(0.0, state, m) for m in cases]
    assert judged == [outcomes.classify(scenario, state, m) for m in cases]
    assert judged[1:3] == [outcomes.Outcome.COLLISION, outcomes.Outcome.CONSTRAINT_VIOLATION]
    broken = state.copy()
    broken[0] = np.inf
    assert rules.check(0.0, broken, cases[0]) == outcomes.Outcome.DIVERGED
