"""From YAML to the immutable :class:`~mm_mujoco.scenario.Scenario`: strict YAML, defaults and
validation, work bounds, the Table II layout generator."""

from mm_mujoco.config.load import bundled_config_path, load_scenario, save_scenario

__all__ = ["bundled_config_path", "load_scenario", "save_scenario"]
