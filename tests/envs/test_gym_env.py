"""The Gymnasium adapter: Gymnasium's own env_checker, the registered id, seeds and episode ends."""

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import mm_mujoco as mm  # noqa: E402
from mm_mujoco.envs.gym_env import ENV_ID, MobileManipulatorGymEnv  # noqa: E402

LEAN = {"sim": {"t_max": 0.1}, "obstacles": {"random": {"seed": 0, "ellipses": 2, "rods": 2}}}


@pytest.mark.render
@pytest.mark.filterwarnings("ignore:.*infinity:UserWarning", "ignore:.*normalized space:UserWarning")
def test_gymnasium_env_checker_passes_over_the_ideal_model():
    env = gymnasium.make(ENV_ID, config=LEAN, backend="ode", render_mode="rgb_array", size=(80, 60))
    check_env(env.unwrapped)
    frame = env.unwrapped.render()
    assert frame.shape == (60, 80, 3) and frame.dtype == np.uint8


@pytest.mark.render
@pytest.mark.filterwarnings("ignore:.*infinity:UserWarning", "ignore:.*normalized space:UserWarning")
@pytest.mark.parametrize("platform", ["wheeled", "ideal"])
def test_gymnasium_env_checker_passes_over_the_mujoco_loop(platform):
    env = gymnasium.make(ENV_ID, config=LEAN, platform=platform, render_mode="rgb_array", size=(80, 60))
    check_env(env.unwrapped)


def test_reset_seed_draws_the_layout_and_is_deterministic():
    env = MobileManipulatorGymEnv(LEAN, backend="ode")
    first, _ = env.reset(seed=5)
    assert env.env.scenario == mm.load_scenario(LEAN, seed=5)
    again, _ = env.reset(seed=5)
    np.testing.assert_array_equal(first["min_EO"], again["min_EO"])
    env.reset(seed=6)
    assert env.env.scenario == mm.load_scenario(LEAN, seed=6)


def test_terminated_and_truncated_follow_the_outcome():
    env = MobileManipulatorGymEnv(LEAN, backend="ode")
    env.reset()
    done = False
    while not done:
        _, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        done = terminated or truncated
    assert truncated and not terminated and info["outcome"] == "timeout"
    env.reset()
    _, _, terminated, truncated, info = env.step(env.action_space.high)
    assert terminated and not truncated and info["outcome"] == "constraint_violation"
    with pytest.raises(gymnasium.error.ResetNeeded):
        env.step(np.zeros(env.action_space.shape))


def test_a_config_without_random_obstacles_keeps_its_layout_on_seeded_reset():
    env = MobileManipulatorGymEnv({"sim": {"t_max": 0.1}}, backend="ode")
    before = env.env.scenario
    env.reset(seed=1)
    assert env.env.scenario == before and env.np_random is not None


def test_a_moving_layout_moves_with_the_episode_and_reset_restarts_it():
    """``obstacles.random.moving``: the drawn obstacles move with the episode's time (the
    observations read them at t), and reset(seed=s) starts the same layout over at t = 0."""
    from mm_mujoco.lbcs import motion, potentials

    moving = {
        "sim": {"t_max": 1.0},
        "obstacles": {
            "random": {
                **LEAN["obstacles"]["random"],
                "ellipses": 6,
                "rods": 6,
                "moving": {"fraction": 0.5, "speed": [2.0, 3.0]},
            }
        },
    }
    env = MobileManipulatorGymEnv(moving, backend="ode")
    first, info = env.reset(seed=3)
    sc = env.env.scenario
    assert sc.moving and info["time"] == 0.0
    zero = np.zeros(env.action_space.shape)
    for _ in range(250):
        obs, _, terminated, truncated, info = env.step(zero)
        assert not (terminated or truncated)
    assert info["time"] == pytest.approx(0.5)
    posed = motion.posed_params(sc.params, motion.scenario_poses(sc, 0.5))
    assert obs["L"] == pytest.approx(potentials.lyapunov(posed, obs["state"]).value, rel=1e-12)
    fixed = potentials.lyapunov(sc.params, obs["state"]).value  # the obstacles where they started
    assert abs(float(obs["L"]) - fixed) > 1e-6 * fixed
    again, _ = env.reset(seed=3)
    for name, value in first.items():
        np.testing.assert_array_equal(again[name], value, err_msg=name)
