"""Old home of the Gymnasium wrapper, kept for one release (0.2.x). Import :mod:`mm_mujoco.envs.gym_env`."""

from mm_mujoco.envs.gym_env import *  # noqa: F403
