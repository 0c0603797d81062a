"""Old home of :class:`~mm_mujoco.envs.env.MobileManipulatorEnv`, kept for one release (0.2.x).

Import from :mod:`mm_mujoco.envs` instead.
"""

from mm_mujoco.envs.env import *  # noqa: F403
from mm_mujoco.envs.env import MobileManipulatorEnv  # noqa: F401
