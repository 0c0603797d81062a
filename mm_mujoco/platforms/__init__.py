"""Registry of the MuJoCo platform variants: the one list the CLI, config, batch and compare read.

>>> platform_names()
('wheeled', 'ideal')
"""

from __future__ import annotations

from ..errors import ConfigError
from .base import Platform
from .ideal import IdealPlatform
from .wheeled import WheeledPlatform

# order matters: the first is the default (mujoco.platform) and the order of listings
PLATFORMS: dict[str, Platform] = {p.name: p for p in (WheeledPlatform(), IdealPlatform())}


class UnknownPlatformError(ConfigError):
    """A platform name that is not in the registry."""


def platform_names() -> tuple[str, ...]:
    """The registered platform names, default first."""
    return tuple(PLATFORMS)


def get_platform(name: str, field: str = "mujoco.platform") -> Platform:
    """The registered platform ``name``; an :class:`UnknownPlatformError` naming ``field`` otherwise."""
    try:
        return PLATFORMS[name]
    except (KeyError, TypeError):
        raise UnknownPlatformError(f"{field}: {name!r} is not one of {', '.join(PLATFORMS)}") from None


__all__ = ["PLATFORMS", "Platform", "UnknownPlatformError", "get_platform", "platform_names"]
