"""The environment over the MuJoCo closed loop: with LbcsPolicy it is ``mm-mujoco run``, bit for bit."""

import unittest

import numpy as np
import pytest
from dm_env import test_utils

import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.envs.env import MobileManipulatorEnv
from mm_mujoco.envs.policies import LbcsPolicy
from mm_mujoco.outcomes import Outcome

LEAN = {"sim": {"t_max": 0.1}}


@pytest.mark.parametrize("platform", ["wheeled", "ideal"])
def test_lbcs_policy_reproduces_the_mujoco_run_bit_for_bit(platform):
    sc = mm.load_scenario(None, overrides=[("sim.t_max", 2.0)])  # the paper scenario, its first 2 s
    env = MobileManipulatorEnv(sc, backend="mujoco", platform=platform)
    policy = LbcsPolicy(sc)
    step = env.reset()
    states = [step.observation["state"]]
    while not step.last():
        step = env.step(policy(step.observation))
        states.append(step.observation["state"])
    run = api.simulate(sc, "mujoco", platform=platform)
    per_sample = round(sc.sim.output_dt / env.control_interval)
    np.testing.assert_array_equal(np.array(states[::per_sample]), run.state)
    assert env.outcome == run.outcome == Outcome.TIMEOUT and env.message == run.message
    assert env.clipped_steps == 0


class WheeledEnvironmentContract(test_utils.EnvironmentTestMixin, unittest.TestCase):
    """dm_env.test_utils over the MuJoCo car, with episodes that end (timeout, then a violation)."""

    def make_object_under_test(self):
        return MobileManipulatorEnv(LEAN)  # defaults: backend mujoco, platform wheeled

    def make_action_sequence(self):
        zero = np.zeros(self.environment.action_spec().shape)
        yield from [zero] * 55 + [self.environment.action_spec().maximum] * 30


def test_driving_into_a_rod_ends_the_episode_as_a_collision():
    # a rod across the robot's way, 2 m ahead of the end-effector, and no braking
    sc = {
        "sim": {"t_max": 3.0},
        "initial": {"v0": 2.0},
        "obstacles": {"rods": [{"start": [7.5, 2.0], "end": [7.5, 8.0]}]},
    }
    env = MobileManipulatorEnv(sc, platform="ideal")
    step = env.reset()
    forward = np.zeros(env.action_spec().shape)
    while not step.last():
        step = env.step(forward)
    assert env.outcome == Outcome.COLLISION and step.discount == 0.0, env.message


@pytest.mark.render
@pytest.mark.parametrize("platform", ["wheeled", "ideal"])
def test_physics_and_render_follow_the_loop(platform):
    env = MobileManipulatorEnv(LEAN, platform=platform)
    env.reset()
    first = env.render(height=90, width=120, camera_id="chase")
    before = env.physics.data.qpos.copy()
    for _ in range(40):
        env.step(np.zeros(env.action_spec().shape))
    assert not np.array_equal(env.physics.data.qpos, before)  # the copy follows the stepped data
    assert first.shape == (90, 120, 3) and first.std() > 5
