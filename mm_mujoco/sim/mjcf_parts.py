"""MJCF conventions shared by the model builder (:mod:`mm_mujoco.sim.mjcf`) and the platforms' pieces.

Contact classes (contype, conaffinity): a pair collides when contype_a & conaffinity_b or
contype_b & conaffinity_a; only wheel–ground and robot–environment pairs are computed.
"""

from __future__ import annotations

import math

GROUND_CONTACT = (1, 0)
WHEEL_CONTACT = (0, 1)  # wheels touch the ground only
ENVIRONMENT_CONTACT = (2, 0)
ROBOT_CONTACT = (0, 2)  # robot geoms touch walls and obstacles only
VISUAL = (0, 0)

COLLISION_GROUP = 3  # hidden collision proxies (the sphere wheels)
ARMATURE = 0.01  # [kg m^2] on every hinge: regularises the small link and wheel inertias


def yaw_quat(angle: float) -> list[float]:
    """MJCF quaternion (w, x, y, z) of a rotation by ``angle`` [rad] about the vertical."""
    return [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]
