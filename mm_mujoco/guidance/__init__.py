"""Guidance: how the LbCS controller is handed its targets (``guidance:`` config block).

``MODES`` maps each ``guidance.mode`` to its :class:`GuidanceMode`; :func:`get_mode` and
:func:`mode_names` are what config validation, the backends and the CLI use.
"""

from __future__ import annotations

from types import MappingProxyType

from .base import GuidanceMode
from .modes import NoGuidance, RouteGuidance

MODES = MappingProxyType({mode.name: mode for mode in (NoGuidance(), RouteGuidance())})


def mode_names() -> tuple[str, ...]:
    """The accepted ``guidance.mode`` values."""
    return tuple(MODES)


def get_mode(name: str) -> GuidanceMode:
    """The mode object for ``guidance.mode`` (KeyError names the mode and the choices)."""
    try:
        return MODES[name]
    except KeyError:
        raise KeyError(f"guidance.mode: {name!r} is not one of {', '.join(MODES)}") from None


__all__ = ["MODES", "GuidanceMode", "get_mode", "mode_names"]
