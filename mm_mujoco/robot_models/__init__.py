"""Kinematic models (``robot.model``), chosen by name through one registry."""

from __future__ import annotations

from mm_mujoco.robot_models.base import ControlOutput, RobotModel
from mm_mujoco.robot_models.car import CarModel
from mm_mujoco.robot_models.domain import check_initial_domain, domain_violations
from mm_mujoco.robot_models.paper import PaperModel
from mm_mujoco.robot_models.registry import MODELS, get_model, model_names, model_of

__all__ = [
    "MODELS",
    "CarModel",
    "ControlOutput",
    "PaperModel",
    "RobotModel",
    "check_initial_domain",
    "domain_violations",
    "get_model",
    "model_names",
    "model_of",
]
