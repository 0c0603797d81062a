"""The platform registry: names, lookup, typed error."""

import pytest

from mm_mujoco import platforms
from mm_mujoco.errors import ConfigError
from mm_mujoco.platforms import PLATFORMS, get_platform, platform_names


def test_names_default_first():
    assert platform_names() == ("wheeled", "ideal")
    assert all(PLATFORMS[name].name == name for name in platform_names())


def test_every_platform_describes_itself():
    for platform in PLATFORMS.values():
        assert platform.description and "\n" not in platform.description


def test_get_platform_returns_the_registered_object():
    assert get_platform("ideal") is PLATFORMS["ideal"]


@pytest.mark.parametrize("bad", ["tracked", "", None])
def test_unknown_platform_is_a_config_error_listing_the_names(bad):
    with pytest.raises(ConfigError, match=r"^robot\.base: .* is not one of wheeled, ideal$"):
        get_platform(bad, field="robot.base")
    with pytest.raises(platforms.UnknownPlatformError, match=r"^mujoco\.platform: "):
        get_platform(bad)
