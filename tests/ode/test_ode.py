import numpy as np
import pytest
from helpers import chain_config

import mm_mujoco as mm
from mm_mujoco import outcomes
from mm_mujoco.config.load import bundled_config_path
from mm_mujoco.ode import backend as ode


@pytest.fixture(scope="module")
def free_run():
    return ode.simulate(mm.load_scenario(bundled_config_path("obstacle_free.yaml")))


def test_obstacle_free_run_reaches_the_target(free_run):
    assert free_run.outcome == "reached"
    assert free_run.final_distance <= free_run.scenario.target_radius
    entered = free_run.t[
        np.argmax(np.hypot(*(free_run.state[:, :2] - free_run.scenario.target_center).T) <= 0.5)
    ]
    assert 100 < entered < 130  # paper-notes: n = 3 enters the target disc at t ≈ 113


def test_L_never_increases_along_the_run(free_run):
    assert np.all(free_run.Ldot <= 0)
    assert np.all(np.diff(free_run.L) <= 1e-9 * free_run.L[:-1])


def test_recorded_Ldot_is_minus_sum_delta_nu_squared(free_run):
    n = free_run.scenario.n
    np.testing.assert_allclose(
        free_run.Ldot, -np.sum(free_run.scenario.delta * free_run.state[:, n + 3 :] ** 2, axis=1), rtol=1e-8
    )


def test_samples_are_on_the_output_grid(free_run):
    dt = free_run.scenario.sim.output_dt
    np.testing.assert_allclose(free_run.t[:-1], dt * np.arange(free_run.t.size - 1), atol=1e-9)
    assert free_run.state.shape == (free_run.t.size, 11) and free_run.u.shape == (free_run.t.size, 5)


@pytest.mark.parametrize("n", [1, 6])
def test_other_arm_lengths_reach_without_obstacles(n):
    run = ode.simulate(mm.load_scenario(chain_config(n)))
    assert run.outcome == "reached"
    assert np.all(run.minima > 0)


def test_same_scenario_gives_bit_identical_trajectories():
    sc = mm.load_scenario(chain_config(2, sim={"t_max": 20.0}))
    a, b = ode.simulate(sc), ode.simulate(sc)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.u, b.u)


def test_timeout_is_an_outcome():
    run = ode.simulate(mm.load_scenario(chain_config(3, sim={"t_max": 5.0})))
    assert run.outcome == "timeout" and run.t[-1] == pytest.approx(5.0)


def test_a_run_past_sim_max_step_rate_ends_as_crawled():
    # 1000 steps of this run span ~1-3 s: a rate of 10/s (1000 steps in 100 s) cuts it after them
    run = ode.simulate(mm.load_scenario(chain_config(3, sim={"max_step_rate": 10.0})))
    assert run.outcome == "crawled"
    assert "its last 1000 steps advanced" in run.message and "sim.max_step_rate 10/s" in run.message
    assert run.t[-1] < 100  # at its first full window (uncut, it enters the target at ≈ 113 s)


@pytest.mark.slow
def test_a_table_ii_seed_stalls_and_is_reported_so():
    """paper-notes: most Table II layouts stall far from the target (seed 0 does)."""
    run = ode.simulate(mm.load_scenario(seed=0))
    assert run.outcome == "stalled"
    assert run.final_distance > 10
    assert np.all(run.Ldot <= 0)


def test_classify_names_each_outcome():
    sc = mm.load_scenario(chain_config(3))
    x = sc.initial_state.copy()
    minima = np.ones(5)
    assert outcomes.classify(sc, x, minima) is None
    assert outcomes.classify(sc, np.full_like(x, np.nan), minima) == "diverged"
    assert outcomes.classify(sc, x, np.array([1, -0.1, 1, 1, 1.0])) == "collision"
    assert outcomes.classify(sc, x, np.array([1, 1, 1, 1, -0.1])) == "constraint_violation"
    rest = x.copy()
    rest[:2] = sc.target_center
    rest[6:] = 0
    assert outcomes.classify(sc, rest, minima) == "reached"
