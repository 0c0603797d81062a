"""The interface of a MuJoCo platform variant (how the robot's base is built, moved and recorded).

A platform object owns its piece of the MJCF, its element names, its constants, its actuation
kernel, its extra recorded arrays and its summary keys; :mod:`mm_mujoco.platforms` holds the
registry that the CLI choices, config validation, batch and compare read.
"""

from __future__ import annotations

from typing import ClassVar


class Platform:
    """One way of carrying the arm: a name, a one-line description, and (in subclasses) the model."""

    name: ClassVar[str]
    description: ClassVar[str]

    def __repr__(self) -> str:
        return f"<platform {self.name}>"
