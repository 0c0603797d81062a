"""Old home of the policies, kept for one release (0.2.x). Import from :mod:`mm_mujoco.envs`."""

from mm_mujoco.envs.policies import *  # noqa: F403
from mm_mujoco.envs.policies import LbcsPolicy, ProportionalPolicy, RandomPolicy  # noqa: F401
