"""The one registry of kinematic models (``robot.model``)."""

from __future__ import annotations

from types import MappingProxyType

from ..errors import ConfigError
from ..scenario import Scenario
from .base import RobotModel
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


def model_of(scenario: Scenario) -> RobotModel:
    """The model a scenario runs (``scenario.model``)."""
    return MODELS[scenario.model]
