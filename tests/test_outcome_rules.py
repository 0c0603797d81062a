"""Outcomes say what happened: a barrier reaching zero is a constraint violation with
finite last values for every solver, and a stall is a state that stays stalled."""

import numpy as np
import pytest
import yaml

import mm_mujoco as mm
from mm_mujoco import outcomes
from mm_mujoco.config.load import bundled_config_path
from mm_mujoco.envs.env import MobileManipulatorEnv
from mm_mujoco.envs.policies import LbcsPolicy
from mm_mujoco.lbcs.controller import _control_kernel
from mm_mujoco.ode.backend import simulate
from mm_mujoco.sim import backend as mujoco_backend


@pytest.mark.parametrize(
    "method",
    ["LSODA", pytest.param("BDF", marks=pytest.mark.slow), pytest.param("Radau", marks=pytest.mark.slow)],
)
def test_a_speed_bound_reached_is_a_constraint_violation_with_finite_last_values(method):
    """gains.delta: 100 drives ω0 onto its bound at t ≈ 12.7 s. On main: LSODA 'diverged' with a NaN
    distance, BDF an internal error, Radau creeping on with 1e-10 s steps (t + 1e-5 s in 100 s of wall)."""
    scenario = mm.load_scenario(
        overrides=[("gains.delta", 100.0), ("sim.method", method), ("sim.t_max", 30.0)]
    )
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


def _stall_run(seed, tol, dwell=20.0):
    scenario = mm.load_scenario(seed=seed, overrides=[("sim.stall_tol", tol), ("sim.stall_dwell", dwell)])
    return scenario, simulate(scenario)


@pytest.mark.slow
def test_a_stall_must_hold_for_the_dwell_not_fire_on_a_momentary_dip():
    """Paper layout, seed 7 (measured, ODE): the instantaneous rule fires at t = 280.9 s on a dip of
    |G/δ| that breaks again; with the 20 s dwell the stall is the state that stays stalled."""
    _, instant = _stall_run(7, 1e-4, 0.0)
    scenario, dwelled = _stall_run(7, 1e-4)
    assert instant.outcome == dwelled.outcome == "stalled"
    # the outcome rule changed, not the trajectory: the samples agree bit for bit up to the earlier end
    shared = instant.t.size - 1
    np.testing.assert_array_equal(instant.state[:shared], dwelled.state[:shared])
    held = _stall_condition(scenario, dwelled)
    after_dip = dwelled.t > instant.t_end
    assert not held[after_dip].all()  # the instantaneous stall was premature: the condition broke
    window = dwelled.t >= dwelled.t_end - scenario.sim.stall_dwell
    assert held[window].all()  # the recorded stall held for its whole dwell


@pytest.mark.parametrize("seed", [7, 1])
def test_t_final_of_a_stall_does_not_move_when_the_tolerance_is_halved(seed):
    """Halving sim.stall_tol stops the run later (measured: 34.4 s on seed 7, 35.5 s on seed 1) but
    ``t_final``, when the robot came to rest, stays on the same sample (measured: 140.46 s, 158.4 s):
    it is not the stop, which moves with the tolerance. The whole trajectory stays recorded."""
    scenario, run = _stall_run(seed, 1e-4)
    _, halved = _stall_run(seed, 5e-5)
    assert run.outcome == halved.outcome == "stalled"
    assert halved.t_end > run.t_end + 1.0  # the stop did move
    assert abs(halved.t_final - run.t_final) <= scenario.sim.output_dt
    for r in (run, halved):
        assert r.t_final < r.t_end == r.t[-1]  # the samples after coming to rest are kept
        assert r.summary()["t_final"] == r.t_final and r.summary()["t_end"] == r.t_end
        assert f"at rest since t = {r.t_final:.2f} s, stopped at t = {r.t_end:.2f} s" in r.message
        q = r.state[:, : scenario.n + 3]
        resting = r.t >= r.t_final
        assert np.abs(q[resting] - q[-1]).max() <= outcomes.REST_DISTANCE
        assert np.abs(q[~resting][-1] - q[-1]).max() > outcomes.REST_DISTANCE


def test_stall_dwell_is_validated():
    with pytest.raises(mm.ConfigError, match="sim.stall_dwell: must be >= 0"):
        mm.load_scenario(overrides=[("sim.stall_dwell", -1.0)])


def _quick_stall(**sim):
    """A lean layout that stalls within ~22 s: one ellipse square across the way to the target,
    the stall tolerance loose (1e-2) so that the stall condition is met early."""
    raw = yaml.safe_load(bundled_config_path("obstacle_free.yaml").read_text())
    raw["target"] = {"center": [20.0, 5.0], "radius": 0.5}
    raw["obstacles"] = {"ellipses": [{"center": [12.0, 5.0], "axes": [2.0, 4.0], "angle": 0.0}], "rods": []}
    raw["sim"] = {"t_max": 40.0, "stall_tol": 1e-2, **sim}
    raw["mujoco"] = {"platform": "ideal"}
    return mm.load_scenario(raw)


def test_the_mujoco_backend_holds_a_stall_for_the_dwell():
    """Measured: the instantaneous rule stops at t = 21.652 s, a 2 s dwell at 23.652 s; the samples
    agree bit for bit up to the earlier end and the condition held over the whole dwell."""
    instant = mujoco_backend.simulate(_quick_stall(stall_dwell=0.0))
    scenario = _quick_stall(stall_dwell=2.0)
    dwelled = mujoco_backend.simulate(scenario)
    assert instant.outcome == dwelled.outcome == "stalled", (instant.message, dwelled.message)
    shared = instant.t.size - 1
    np.testing.assert_array_equal(instant.state[:shared], dwelled.state[:shared])
    assert dwelled.t_end >= instant.t_end + scenario.sim.stall_dwell - scenario.mujoco.timestep
    window = dwelled.t >= dwelled.t_end - scenario.sim.stall_dwell
    assert _stall_condition(scenario, dwelled)[window].all()
    assert dwelled.t_final < dwelled.t_end and f"at rest since t = {dwelled.t_final:.2f} s" in dwelled.message


def test_a_physics_step_the_mujoco_kernel_did_not_flag_breaks_the_hold():
    """The kernel returns CHECK only for states its pre-check lets through: a gap in the checked
    steps means a state that could not end the run, so the dwell starts again after it."""
    scenario = _quick_stall(stall_dwell=0.0095)  # just under 5 physics steps of 2 ms
    state = mujoco_backend.simulate(_quick_stall(stall_dwell=0.0)).state[-1]  # a stalled state
    minima, h = np.ones(5), scenario.mujoco.timestep

    def checks(watch, ks):
        return [watch.check_step(k, k * h, state, minima) for k in ks]

    assert checks(mujoco_backend._Watch(scenario), range(6)) == [None] * 5 + ["stalled"]
    gapped = mujoco_backend._Watch(scenario)
    assert checks(gapped, [0, 1, 2, 3, 4, 6, 7, 8, 9, 10]) == [None] * 10  # no step 5: held anew from 6
    assert checks(gapped, [11]) == ["stalled"]


def test_the_environment_ends_a_stall_and_dates_it_as_mm_mujoco_run_does():
    """Over the MuJoCo loop the environment with LbcsPolicy is the run: the same states every
    sample, through the periods the kernel cuts short to look at a slow state, the same stop
    after the dwell and the same date for the stall."""
    scenario = _quick_stall(stall_dwell=2.0)
    env = MobileManipulatorEnv(scenario, backend="mujoco", platform="ideal")
    policy = LbcsPolicy(scenario)
    step = env.reset()
    states = [step.observation["state"]]
    while not step.last():
        step = env.step(policy(step.observation))
        states.append(step.observation["state"])
    run = mujoco_backend.simulate(scenario)
    assert env.outcome == run.outcome == "stalled"
    assert (env.t, env.t_final, env.message) == (run.t_end, run.t_final, run.message)
    assert env.t_final < env.t - 0.5
    per_sample = round(scenario.sim.output_dt / env.control_interval)
    sampled = np.array(states[::per_sample])
    np.testing.assert_array_equal(sampled, run.state[: len(sampled)])
    assert f"at rest since t = {env.t_final:.2f} s, stopped at t = {env.t:.2f} s" in env.message
