"""Kinematic models (``robot.model``), chosen by name through one registry (issue 11)."""

from __future__ import annotations

from types import MappingProxyType

from ..errors import ConfigError
from .base import ControlOutput, RobotModel
from .car import CarModel
from .paper import PaperModel

MODELS = MappingProxyType({m.name: m() for m in (PaperModel, CarModel)})


def model_names() -> tuple[str, ...]:
    """The valid ``robot.model`` values, the default first."""
    return tuple(MODELS)


def get_model(name: str) -> RobotModel:
    """The model object registered under ``name`` (``robot.model``)."""
    try:
        return MODELS[name]
    except KeyError:
        raise ConfigError(f"robot.model: {name!r} is not one of {', '.join(MODELS)}") from None


__all__ = ["MODELS", "CarModel", "ControlOutput", "PaperModel", "RobotModel", "get_model", "model_names"]
