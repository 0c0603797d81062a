"""The ``ideal`` platform: the paper's no-sideslip kinematics held exactly by inverse dynamics."""

from __future__ import annotations

from .base import Platform


class IdealPlatform(Platform):
    name = "ideal"
    description = "the chassis on planar joints (x, y, yaw), no sideslip by inverse dynamics"
