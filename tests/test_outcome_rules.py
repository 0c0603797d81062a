"""Outcomes say what happened (issue 12): a barrier reaching zero is a constraint violation with
finite last values for every solver, and a stall is a state that stays stalled."""

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco import outcomes
from mm_mujoco.controller import _control_kernel
from mm_mujoco.ode import simulate


@pytest.mark.parametrize(
    "method", ["LSODA", pytest.param("BDF", marks=pytest.mark.slow), pytest.param("Radau", marks=pytest.mark.slow)]
)
def test_a_speed_bound_reached_is_a_constraint_violation_with_finite_last_values(method):
    """gains.delta: 100 drives ω0 onto its bound at t ≈ 12.7 s. On main: LSODA 'diverged' with a NaN
    distance, BDF an internal error, Radau creeping on with 1e-10 s steps (t + 1e-5 s in 100 s of wall)."""
    scenario = mm.load_scenario(overrides=[("gains.delta", 100.0), ("sim.method", method), ("sim.t_max", 30.0)])
    run = simulate(scenario)
    assert run.outcome == "constraint_violation", run.message
    assert "U" in run.message and 12.5 < run.t_final < 12.8
    assert np.all(np.isfinite(run.state[-1])) and np.isfinite(run.final_distance)
    assert np.all(np.isfinite(run.minima[-1])) and run.minima[-1, 4] < 1e-5  # U is the one at 0
    assert run.minima[:-1, 4].min() > 0  # recorded samples before the end stay inside D(L)


def test_a_barrier_at_its_round_off_floor_counts_as_zero(paper_scenario):
    floors = outcomes.barrier_floors(paper_scenario)
    state = paper_scenario.initial_state
    minima = np.array([1.0, 1.0, 1.0, 1.0, floors[4] / 2])  # U within round-off of 0
    assert outcomes.classify(paper_scenario, state, minima) == "constraint_violation"
    minima[4] = 1e-9  # small but resolved: not yet at the bound
    assert outcomes.classify(paper_scenario, state, minima) is None


def _stall_condition(scenario, run):
    """Per recorded sample: every speed below speed_tol and every |G/δ| below stall_tol."""
    p, n = scenario.params, scenario.n
    slow = np.max(np.abs(run.state[:, n + 3 :]), axis=1) < scenario.sim.speed_tol
    g = np.array([np.max(np.abs(_control_kernel(x, *p)[1] / p.delta)) for x in run.state])
    return slow & (g < scenario.sim.stall_tol)


@pytest.mark.slow
def test_a_stall_must_hold_for_the_dwell_not_fire_on_a_momentary_dip():
    """Paper layout, seed 7 (measured, ODE): the instantaneous rule fires at t = 280.9 s on a dip of
    |G/δ| that breaks again; with the 20 s dwell the stall is the state that stays stalled."""
    def run(tol, dwell):
        scenario = mm.load_scenario(seed=7, overrides=[("sim.stall_tol", tol), ("sim.stall_dwell", dwell)])
        return scenario, simulate(scenario)

    _, instant = run(1e-4, 0.0)
    scenario, dwelled = run(1e-4, 20.0)
    _, halved = run(5e-5, 20.0)
    assert instant.outcome == dwelled.outcome == halved.outcome == "stalled"
    # the outcome rule changed, not the trajectory: the samples agree bit for bit up to the earlier end
    shared = instant.t.size - 1
    np.testing.assert_array_equal(instant.state[:shared], dwelled.state[:shared])
    held = _stall_condition(scenario, dwelled)
    after_dip = dwelled.t > instant.t_final
    assert not held[after_dip].all()  # the instantaneous stall was premature: the condition broke
    window = dwelled.t >= dwelled.t_final - scenario.sim.stall_dwell
    assert held[window].all()  # the recorded stall held for its whole dwell
    # halving the tolerance moves the end only by the slow settling (measured 34.4 s; the
    # instantaneous rule moves 41.4 s here and 71.9 s on seed 1), never to an earlier dip
    assert dwelled.t_final < halved.t_final < dwelled.t_final + 2 * scenario.sim.stall_dwell


def test_stall_dwell_is_validated():
    with pytest.raises(mm.ConfigError, match="sim.stall_dwell: must be >= 0"):
        mm.load_scenario(overrides=[("sim.stall_dwell", -1.0)])
