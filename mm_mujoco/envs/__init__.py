"""Environments for learning and evaluation: dm_env, Gymnasium, the baseline policies, the viewer."""

from mm_mujoco.envs.env import MobileManipulatorEnv
from mm_mujoco.envs.policies import LbcsPolicy, ProportionalPolicy, RandomPolicy

__all__ = ["LbcsPolicy", "MobileManipulatorEnv", "ProportionalPolicy", "RandomPolicy"]
