"""The ``wheeled`` platform: a car on four wheels in frictional contact with the ground."""

from __future__ import annotations

from .base import Platform


class WheeledPlatform(Platform):
    name = "wheeled"
    description = "a car: driven rear wheels and Ackermann-steered front wheels on the ground"
