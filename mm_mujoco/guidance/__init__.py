"""Guidance: how the LbCS controller is handed its targets (``guidance:`` config block).

``MODES`` maps each ``guidance.mode`` to its :class:`GuidanceMode`; :func:`get_mode` and
:func:`mode_names` are what config validation, the backends and the CLI use.
"""

from __future__ import annotations

from mm_mujoco.guidance.base import GuidanceMode
from mm_mujoco.guidance.modes import NoGuidance, RouteGuidance
from mm_mujoco.registry import Registry

MODES: Registry[GuidanceMode] = Registry("guidance.mode", [NoGuidance(), RouteGuidance()])


def mode_names() -> tuple[str, ...]:
    """The accepted ``guidance.mode`` values."""
    return MODES.names()


def get_mode(name: str) -> GuidanceMode:
    """The mode object for ``guidance.mode`` (a ConfigError names the mode and the choices)."""
    return MODES.get(name)


__all__ = ["MODES", "GuidanceMode", "get_mode", "mode_names"]
