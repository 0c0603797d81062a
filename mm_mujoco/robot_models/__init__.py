"""Kinematic models (``robot.model``), chosen by name through one registry (issue 11)."""

from __future__ import annotations

from .base import ControlOutput, RobotModel
from .car import CarModel
from .domain import check_initial_domain, domain_violations
from .paper import PaperModel
from .registry import MODELS, get_model, model_names, model_of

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
