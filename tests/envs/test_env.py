"""The dm_env environment over the ideal model: dm_env's own contract checks, the closed loop it
reproduces with LbcsPolicy, reward, episode ends, seeds and errors."""

import math
import unittest

import numpy as np
import pytest
from dm_env import StepType, test_utils

import mm_mujoco as mm
from mm_mujoco.envs.env import MobileManipulatorEnv, action_bounds
from mm_mujoco.envs.policies import LbcsPolicy
from mm_mujoco.envs.stepping import control_interval
from mm_mujoco.ode import backend as ode
from mm_mujoco.outcomes import Outcome

LEAN = {"sim": {"t_max": 0.1}}  # obstacle-free default robot, 50 control intervals


def episode(env, policy, limit=None):
    """Step to the episode's end (or ``limit`` steps): the time steps and the sampled states."""
    steps = [env.reset()]
    while not steps[-1].last() and (limit is None or len(steps) <= limit):
        steps.append(env.step(policy(steps[-1].observation)))
    return steps


class OdeEnvironmentContract(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env.test_utils: specs, FIRST/MID/LAST order, reset after LAST, with episodes that end."""

    def make_object_under_test(self):
        return MobileManipulatorEnv(LEAN, backend="ode")

    def make_action_sequence(self):
        zero = np.zeros(self.environment.action_spec().shape)
        brake = self.environment.action_spec().minimum  # v0 below −v_max at once: constraint_violation
        yield from [zero] * 60 + [brake] * 3 + [zero] * 5


def test_lbcs_policy_reproduces_the_ode_run_within_the_sample_and_hold_error():
    """The ODE run applies u continuously; the environment holds it over each control interval
    (zero-order hold). Their difference is that hold: it stays below 1 cm and halves with the interval."""
    errors = []
    for timestep in (0.002, 0.001):
        sc = mm.load_scenario(
            None, overrides=[("sim.t_max", 2.0), ("mujoco.timestep", timestep), ("sim.output_dt", 0.02)]
        )
        env = MobileManipulatorEnv(sc, backend="ode")
        steps = episode(env, LbcsPolicy(sc))
        states = np.array([s.observation["state"] for s in steps])
        times = control_interval(sc) * np.arange(len(states))
        run = ode.simulate(sc)
        at = np.searchsorted(times, run.t - 1e-9)
        errors.append(np.hypot(*(states[at, :2] - run.state[:, :2]).T).max())
        print(f"hold interval {control_interval(sc)} s: max end-effector difference {errors[-1]:.3g} m")
        assert env.outcome == run.outcome == Outcome.TIMEOUT and env.clipped_steps == 0
    assert errors[0] < 0.01
    assert 1.6 < errors[0] / errors[1] < 2.4  # first order in the hold interval


def test_reward_is_the_decrease_of_l_and_replaceable():
    env = MobileManipulatorEnv(LEAN, backend="ode")
    steps = episode(env, LbcsPolicy(env.scenario))
    total = sum(s.reward for s in steps[1:])
    assert total == pytest.approx(steps[0].observation["L"] - steps[-1].observation["L"], rel=1e-12)
    assert all(s.reward > 0 for s in steps[1:])  # Theorem 1: L falls along the closed loop
    calls = []

    def constant(previous, current, outcome):
        calls.append(outcome)
        return -1.0

    custom = MobileManipulatorEnv(LEAN, backend="ode", reward=constant)
    steps = episode(custom, LbcsPolicy(custom.scenario))
    assert {s.reward for s in steps[1:]} == {-1.0} and calls[-1] == Outcome.TIMEOUT


def test_timeout_truncates_and_a_violation_terminates():
    env = MobileManipulatorEnv(LEAN, backend="ode")
    steps = episode(env, LbcsPolicy(env.scenario))
    assert steps[-1].step_type == StepType.LAST and steps[-1].discount == 1.0
    assert env.outcome == Outcome.TIMEOUT and len(steps) - 1 == round(0.1 / env.control_interval)
    env.reset()
    last = env.step(env.action_spec().maximum)  # v0 beyond v_max after one interval
    assert last.last() and last.discount == 0.0 and env.outcome == Outcome.CONSTRAINT_VIOLATION
    assert "U" in env.message
    assert env.step(np.zeros(env.scenario.n + 2)).first()  # dm_env: step after LAST restarts


def test_observations_name_the_state_parts():
    env = MobileManipulatorEnv(LEAN, backend="ode")
    obs = env.reset().observation
    n, x = env.scenario.n, env.scenario.initial_state
    np.testing.assert_array_equal(obs["state"], x)
    np.testing.assert_array_equal(np.concatenate([obs["ee"], obs["theta"], obs["nu"]]), x)
    assert obs["distance"] == pytest.approx(math.hypot(*(x[:2] - env.scenario.target_center)))
    assert obs["theta"].shape == (n + 1,) and obs["min_EO"] == math.inf  # no ellipses
    assert obs["L"] > 0 and obs["time"] == 0.0


def test_actions_outside_the_bounds_are_clipped_and_counted():
    env = MobileManipulatorEnv(LEAN, backend="ode")
    env.reset()
    bound = action_bounds(env.scenario)
    env.step(np.zeros_like(bound))
    assert env.clipped_steps == 0
    env.reset()
    env.step(-10 * bound)
    assert env.clipped_steps == 1


def test_a_seed_draws_a_new_table_ii_layout():
    drawn = MobileManipulatorEnv(None, backend="ode", seed=3).scenario
    assert drawn == mm.load_scenario(None, seed=3)
    assert drawn != mm.load_scenario()


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"backend": "bullet"}, "backend: 'bullet'"),
        ({"platform": "tracked"}, "platform: 'tracked'"),
        ({"scenario": mm.load_scenario(LEAN), "seed": 1}, "seed:"),
    ],
)
def test_bad_arguments_are_config_errors(kwargs, fragment):
    with pytest.raises(mm.ConfigError, match=fragment):
        MobileManipulatorEnv(**{"scenario": LEAN, "backend": "ode", **kwargs})


def test_a_bad_action_shape_is_named():
    env = MobileManipulatorEnv(LEAN, backend="ode")
    env.reset()
    with pytest.raises(mm.ConfigError, match="action: shape"):
        env.step(np.zeros(2))


@pytest.mark.render
def test_render_shows_the_scene_posed_at_the_state():
    env = MobileManipulatorEnv({"sim": {"t_max": 1.0}}, backend="ode")
    step = env.reset()
    first = env.render(height=120, width=160)
    qpos_before = env.physics.data.qpos.copy()
    policy = LbcsPolicy(env.scenario)
    for _ in range(200):
        step = env.step(policy(step.observation))
    assert first.shape == (120, 160, 3) and first.dtype == np.uint8 and first.std() > 5
    assert not np.array_equal(env.physics.data.qpos, qpos_before)  # posed at the new state
    assert env.render(height=120, width=160, camera_id="track").shape == (120, 160, 3)


@pytest.mark.parametrize("pull", [1.0, 6.0])
def test_a_route_is_followed_leg_by_leg_as_the_guided_run_does(pull):
    """A rod wall between start and target (tests/test_guidance.py): the guided ODE run hands over at
    each waypoint; the environment hands the policy the same waypoints at nearly the same times
    (within the zero-order hold's drift, 0.2 s over the first three legs), and with
    ``guidance.pull`` each leg's pull (observation ``pull``), which the policy drives with."""
    from helpers import chain_config

    from mm_mujoco.ode.backend import simulate as simulate_guided

    raw = chain_config(
        3,
        target={"center": [16.0, 6.0], "radius": 0.5},
        obstacles={"rods": [{"start": [10.0, 0.0], "end": [10.0, 12.0]}]},
        guidance={"mode": "route", "pull": pull},
        sim={"t_max": 45.0},
    )
    sc = mm.load_scenario(raw)
    run = simulate_guided(sc)
    env = MobileManipulatorEnv(sc, backend="ode")
    steps = episode(env, LbcsPolicy(sc))
    targets = [tuple(s.observation["target"]) for s in steps]
    visited = list(dict.fromkeys(targets))  # in order of first appearance
    expected = [tuple(p) for p in sc.guidance.waypoints[: len(visited)]]
    assert len(visited) == len(run.extra_summary["switch_times"]) + 1 >= 4 and visited == expected
    switches = [env.control_interval * targets.index(p) for p in visited[1:]]
    np.testing.assert_allclose(switches, run.extra_summary["switch_times"], atol=0.2)
    pulls = [float(steps[targets.index(p)].observation["pull"]) for p in visited]
    np.testing.assert_allclose(pulls, run.extra_summary["leg_pulls"][: len(visited)], rtol=0.01)
    assert max(pulls) == pytest.approx(pull) if pull == 1.0 else max(pulls) > 1.5
