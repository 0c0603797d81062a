"""The one registry of kinematic models (``robot.model``)."""

from __future__ import annotations

from mm_mujoco.registry import Registry
from mm_mujoco.robot_models.base import RobotModel
from mm_mujoco.robot_models.car import CarModel
from mm_mujoco.robot_models.paper import PaperModel
from mm_mujoco.scenario import Scenario

MODELS: Registry[RobotModel] = Registry("robot.model", [PaperModel(), CarModel()])


def model_names() -> tuple[str, ...]:
    """The valid ``robot.model`` values, the default first."""
    return MODELS.names()


def get_model(name: str) -> RobotModel:
    """The model object registered under ``name`` (``robot.model``)."""
    return MODELS.get(name)


def model_of(scenario: Scenario) -> RobotModel:
    """The model a scenario runs (``scenario.model``)."""
    return MODELS.get(scenario.model)
