"""Registry of the MuJoCo platform variants: the one list the CLI, batch and compare read.

>>> platform_names()
('wheeled', 'ideal')
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mm_mujoco.registry import Registry, UnknownNameError
from mm_mujoco.sim.platforms.base import Platform
from mm_mujoco.sim.platforms.ideal import IdealPlatform
from mm_mujoco.sim.platforms.wheeled import WheeledPlatform

if TYPE_CHECKING:
    from mm_mujoco.scenario import Scenario

# order matters: the first is the default (mujoco.platform) and the order of listings
PLATFORMS: Registry[Platform] = Registry("mujoco.platform", [WheeledPlatform(), IdealPlatform()])

#: a platform name that is not in the registry
UnknownPlatformError = UnknownNameError


def platform_names() -> tuple[str, ...]:
    """The registered platform names, default first."""
    return PLATFORMS.names()


def get_platform(name: str, field: str = "mujoco.platform") -> Platform:
    """The registered platform ``name``; an :class:`UnknownPlatformError` naming ``field`` otherwise."""
    return PLATFORMS.get(name, field)


def resolve_platform(scenario: Scenario, platform: Platform | str | None = None) -> Platform:
    """The platform object a run uses: ``platform`` itself, the one it names, or (None) the
    scenario's ``mujoco.platform``. Names become objects here, once; code below takes objects."""
    if isinstance(platform, Platform):
        return platform
    return get_platform(scenario.mujoco.platform if platform is None else platform)


__all__ = [
    "PLATFORMS",
    "Platform",
    "UnknownPlatformError",
    "get_platform",
    "platform_names",
    "resolve_platform",
]
