"""Names of the MJCF elements that code outside the model builder reads (one place, no literals).

The builder (:mod:`mm_mujoco.sim.mjcf`) creates them; the control loop, the platforms and the renderer
look them up. Platform-specific elements (joints, actuators, wheels) are named by their platform
(:mod:`mm_mujoco.sim.platforms`).
"""

from __future__ import annotations

# bodies
CHASSIS = "chassis"
ENVIRONMENT = "environment"  # the static body holding walls and obstacles
# geoms
CHASSIS_BOX = "chassis_box"
GROUND = "ground"
TARGET = "target"  # the visual target disc
# sites
EE = "ee"  # the end-effector, at the tip of link n
REAR_AXLE = "rear_axle"  # mid rear axle: p_0 − ℓ0/2 e(θ0)
ARM_BASE = "arm_base"
# sensors
REAR_AXLE_VEL = "rear_axle_vel"  # velocimeter at the rear axle: (forward v0, lateral slip, vertical)
CHASSIS_ANGVEL = "chassis_angvel"  # chassis angular velocity (z component: ω0)
ROBOT_CONTACTS = "robot_contacts"  # contact count between the robot and the environment
# cameras
OVERVIEW = "overview"  # fixed, the whole workspace
TRACK = "track"  # top-down, following the chassis
CHASE = "chase"  # behind the chassis
CAMERAS = (OVERVIEW, TRACK, CHASE)
# keyframe
INITIAL = "initial"  # the scenario's initial state


def link(k: int) -> str:
    """Body (and capsule geom) of link k = 1..n."""
    return f"link{k}"


def joint(k: int) -> str:
    """Hinge of link k = 1..n (θk)."""
    return f"joint{k}"


def arm_actuator(k: int) -> str:
    """Actuator of joint k = 1..n."""
    return f"arm{k}"


def disc(m: int) -> str:
    """Protective disc m = 0..n (0: the platform)."""
    return f"disc{m}"
