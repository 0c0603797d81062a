"""The MuJoCo model of a scenario, composed with ``dm_control.mjcf`` (no XML templates).

World frame = the paper's plane: x, y in the workspace (0, η1) × (0, η2), z up. One tree holds

* the ground (a plane over the workspace), four boundary walls and a visual target disc;
* the obstacles, as geoms of the static body ``environment``: ellipses as 48-sided elliptic prisms
  (inscribed convex meshes, cross-section within 0.3 % of the ellipse) and rods as capsules lying
  at the arm plane; a moving obstacle's geom is the same, held by its own mocap body
  (:mod:`mm_mujoco.sim.moving`: ``moving_ellipse{i}``, ``moving_rod{k}``, each with a contact
  sensor after ``robot_contacts``);
* the platform ``chassis`` (box ℓ0 × b0 centred on the platform reference point p_0, eqs 3–4),
  its joints, wheels and actuators from the platform object (``wheeled``: a free body on two
  driven rear wheels and two steered front wheels in frictional contact with the ground;
  ``ideal``: the same chassis on joints x, y and yaw, wheels drawn but not simulated);
* the arm: link k is a capsule on a hinge about the vertical, link 1 mounted at the mid front
  axle, the site ``ee`` at the tip of link n.

Collision filtering (contype/conaffinity) computes only wheel–ground and robot–environment
contacts. Robot collision geoms lie inside their protective discs by at least ``rod_radius``, so a
physical contact always means that some protective disc overlaps an obstacle or crosses a wall.
(The converse fails, and so does "contact ⇒ EO ≤ 0": the paper's inflated ellipse with semi-axes
(A + r, B + r) does not contain the r-neighbourhood of an elongated ellipse.)

The names other modules read are in :mod:`mm_mujoco.sim.names` (bodies ``chassis``, ``link1..n``; site
``ee``; cameras; sensors; the keyframe ``initial``, the scenario's initial state); the platform's
own joints, actuators and wheels come from its object in :mod:`mm_mujoco.sim.platforms`.
Protective discs are visual geoms in group :data:`DISC_GROUP` (hidden by default) unless
``discs=True`` puts them in the visible :data:`VISIBLE_DISC_GROUP`.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np
from dm_control import mjcf

from mm_mujoco.errors import ConfigError
from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.robot_models import model_of
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim import moving, names
from mm_mujoco.sim.mjcf_parts import (
    ARMATURE,
    ENVIRONMENT_CONTACT,
    GROUND_CONTACT,
    ROBOT_CONTACT,
    VISUAL,
    yaw_quat,
)
from mm_mujoco.sim.platforms import Platform, platform_names, resolve_platform
from mm_mujoco.sim.vehicle import wheel_offsets

PLATFORMS = platform_names()
DISC_GROUP = 4  # MuJoCo shows geom groups 0–2 by default: 4 is hidden until a viewer enables it
VISIBLE_DISC_GROUP = 2
ELLIPSE_SIDES = 48

_CLEARANCE = 0.02  # [m] vertical gap between the chassis top and the arm capsules
_WALL_THICKNESS = 0.3  # [m]
_TYRE_HALF_WIDTH = 0.08  # [m] drawn tyre
_IMPRATIO = 10.0  # friction-to-normal impedance ratio: stiffer lateral grip at the wheels

_COLORS = {
    "chassis": (0.2, 0.4, 0.8, 1.0),
    "link": (0.95, 0.55, 0.1, 1.0),
    "hub": (0.3, 0.3, 0.3, 1.0),
    "tyre": (0.1, 0.1, 0.1, 1.0),
    "ellipse": (0.7, 0.3, 0.3, 1.0),
    "rod": (0.35, 0.35, 0.45, 1.0),
    "wall": (0.6, 0.6, 0.55, 1.0),
    "target": (0.1, 0.8, 0.2, 0.6),
    "disc": (0.2, 0.7, 1.0, 0.25),
    "ee": (1.0, 0.1, 0.1, 1.0),
}


class Heights(NamedTuple):
    """Vertical layout [m] above the ground: wheel centres, chassis box, arm plane, obstacles."""

    wheel: float  # the chassis origin at rest
    chassis_bottom: float
    chassis_top: float
    arm: float
    obstacle: float  # top of walls and elliptic prisms


def heights(scenario: Scenario) -> Heights:
    """The vertical layout; a ConfigError names the setting when it leaves no room for the chassis."""
    s = scenario.mujoco
    bottom = 0.5 * s.wheel_radius
    top = s.height - s.link_radius - _CLEARANCE
    if top <= bottom + 0.05:
        least = bottom + 0.05 + s.link_radius + _CLEARANCE
        raise ConfigError(
            f"mujoco.height: {s.height:g} leaves no room for the chassis between {bottom:g} m "
            f"(half the wheel radius) and the arm capsules; use > {least:g}"
        )
    if s.rod_radius <= s.link_radius + _CLEARANCE:
        raise ConfigError(
            f"mujoco.rod_radius: {s.rod_radius:g} must exceed link_radius + {_CLEARANCE:g} "
            f"= {s.link_radius + _CLEARANCE:g} so that rods reach the chassis as well as the arm"
        )
    return Heights(s.wheel_radius, bottom, top, s.height, s.height + 0.5)


def capsule_half_length(scenario: Scenario, k: int) -> float:
    """Half length of link k's capsule axis [m] (k = 1..n).

    Shortened so that capsule + ``rod_radius`` stays inside the protective disc r_k about the link
    centre, and link n's capsule ends at the end-effector.
    """
    s = scenario.mujoco
    ell = scenario.links[k - 1]
    radius = scenario.radii[k]
    half = min(ell / 2 - s.link_radius, radius - s.link_radius - s.rod_radius)
    return max(half, 0.01 * ell)


def _xyaxes(position: np.ndarray, target: np.ndarray) -> list[float]:
    """MJCF camera ``xyaxes`` for a camera at ``position`` looking at ``target`` (z up)."""
    forward = np.asarray(target, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:  # straight down: keep the world x axis to the right
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(-forward, right)
    return [*right.tolist(), *up.tolist()]


class _Builder:
    """Grows one RootElement; records joints and actuators in model order for the keyframe."""

    def __init__(self, scenario: Scenario, platform: Platform, discs: bool) -> None:
        self.sc = scenario
        self.platform = platform
        self.disc_group = VISIBLE_DISC_GROUP if discs else DISC_GROUP
        self.h = heights(scenario)
        self.root = mjcf.RootElement(model=f"mm_{platform.name}_n{scenario.n}")
        self.qpos: list[float] = []
        self.qvel: list[float] = []
        self.ctrl: list[float] = []
        self.init = _InitialMotion(scenario)
        self.moving = moving.moving_bodies(scenario)

    # ------------------------------------------------------------------ top level
    def build(self) -> mjcf.RootElement:
        self._options()
        self._assets()
        self._world()
        self._environment()
        chassis = self._chassis()
        self._arm(chassis)
        self.platform.add_running_gear(self, chassis)
        self._sensors()
        self.root.keyframe.add("key", name=names.INITIAL, qpos=self.qpos, qvel=self.qvel, ctrl=self.ctrl)
        return self.root

    def _options(self) -> None:
        r, s = self.root, self.sc.mujoco
        r.compiler.angle = "radian"
        r.option.timestep = s.timestep
        r.option.integrator = "implicitfast"
        r.option.cone = "elliptic"
        r.option.impratio = _IMPRATIO
        width, height = self.sc.workspace
        r.statistic.center = [width / 2, height / 2, 0.0]
        r.statistic.extent = float(max(width, height))
        getattr(r.visual, "global").offwidth = 1920
        getattr(r.visual, "global").offheight = 1080
        # no multisampling: on CPU rendering (Mesa llvmpipe) 4× MSAA makes frames ~2.7× slower
        r.visual.quality.offsamples = 0
        r.visual.map.znear = 0.01
        r.visual.map.zfar = 50.0
        r.visual.headlight.ambient = [0.4, 0.4, 0.4]
        r.visual.headlight.diffuse = [0.5, 0.5, 0.5]

    def _assets(self) -> None:
        a = self.root.asset
        a.add(
            "texture",
            name="sky",
            type="skybox",
            builtin="gradient",
            rgb1=[0.6, 0.75, 0.9],
            rgb2=[0.1, 0.15, 0.25],
            width=256,
            height=256,
        )
        a.add(
            "texture",
            name="grid",
            type="2d",
            builtin="checker",
            rgb1=[0.85, 0.85, 0.82],
            rgb2=[0.75, 0.75, 0.72],
            width=256,
            height=256,
            mark="edge",
            markrgb=[0.6, 0.6, 0.6],
        )
        a.add("material", name="ground", texture="grid", texrepeat=[0.5, 0.5], texuniform=True)
        for key, rgba in _COLORS.items():
            a.add("material", name=key, rgba=list(rgba))

    # ------------------------------------------------------------------ world
    def _world(self) -> None:
        w = self.root.worldbody
        width, height = self.sc.workspace
        margin = _WALL_THICKNESS + 2.0
        w.add(
            "light",
            name="sun",
            directional=True,
            pos=[width / 2, height / 2, 60.0],
            dir=[0.2, 0.3, -1.0],
            diffuse=[0.6, 0.6, 0.6],
            castshadow=False,
        )
        mu = self.sc.mujoco.friction
        w.add(
            "geom",
            name=names.GROUND,
            type="plane",
            pos=[width / 2, height / 2, 0.0],
            size=[width / 2 + margin, height / 2 + margin, 0.1],
            material="ground",
            friction=[mu, 0.005, 0.0001],
            solref=[self.sc.mujoco.contact_timeconst, 1.0],
            contype=GROUND_CONTACT[0],
            conaffinity=GROUND_CONTACT[1],
        )
        w.add(
            "geom",
            name=names.TARGET,
            type="cylinder",
            pos=[*self.sc.target_center, 0.005],
            size=[self.sc.target_radius, 0.005],
            material="target",
            contype=0,
            conaffinity=0,
            group=1,
        )
        look = np.array([width / 2, 0.45 * height, 0.0])
        span = max(width, height)
        eye = np.array([width / 2, -0.35 * span, 1.05 * span])
        w.add(
            "camera",
            name=names.OVERVIEW,
            mode="fixed",
            pos=eye.tolist(),
            xyaxes=_xyaxes(eye, look),
            fovy=45.0,
        )

    def _environment(self) -> None:
        """Walls (left, lower, right, upper: the paper's W order) and obstacles, one static body."""
        env = self.root.worldbody.add("body", name=names.ENVIRONMENT)
        width, height = self.sc.workspace
        top, t = self.h.obstacle, _WALL_THICKNESS
        walls = {
            "left": ([-t / 2, height / 2], [t / 2, height / 2 + t]),
            "lower": ([width / 2, -t / 2], [width / 2 + t, t / 2]),
            "right": ([width + t / 2, height / 2], [t / 2, height / 2 + t]),
            "upper": ([width / 2, height + t / 2], [width / 2 + t, t / 2]),
        }
        for name, (centre, half) in walls.items():
            env.add(
                "geom",
                name=f"wall_{name}",
                type="box",
                pos=[*centre, top / 2],
                size=[*half, top / 2],
                material="wall",
                contype=ENVIRONMENT_CONTACT[0],
                conaffinity=ENVIRONMENT_CONTACT[1],
            )
        angles = 2 * math.pi * np.arange(ELLIPSE_SIDES) / ELLIPSE_SIDES
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        unit_prism = (
            np.concatenate([np.c_[ring, np.zeros(ELLIPSE_SIDES)], np.c_[ring, np.ones(ELLIPSE_SIDES)]])
            .ravel()
            .round(12)
        )  # short, reproducible text in the XML
        for i, (centre, axes, angle) in enumerate(
            zip(self.sc.ellipse_center, self.sc.ellipse_axes, self.sc.ellipse_angle, strict=True)
        ):
            mesh = self.root.asset.add(
                "mesh", name=f"ellipse{i}", vertex=unit_prism.tolist(), scale=[axes[0], axes[1], top]
            )
            body, pos = env, [*centre, 0.0]
            if ("ellipse", i) in self.moving:  # a mocap body at the centre, yawed by ψ
                body = self._mocap("ellipse", i, pos, yaw_quat(float(angle)))
                pos, angle = [0.0, 0.0, 0.0], 0.0
            body.add(
                "geom",
                name=f"ellipse{i}",
                type="mesh",
                mesh=mesh,
                pos=pos,
                quat=yaw_quat(float(angle)),
                material="ellipse",
                contype=ENVIRONMENT_CONTACT[0],
                conaffinity=ENVIRONMENT_CONTACT[1],
            )
        z = self.h.arm
        for i, (start, end) in enumerate(zip(self.sc.rod_start, self.sc.rod_end, strict=True)):
            body, fromto = env, [*start, z, *end, z]
            if ("rod", i) in self.moving:  # a mocap body at the midpoint, on the arm plane
                mid = 0.5 * (start + end)
                body = self._mocap("rod", i, [*mid, z], [1.0, 0.0, 0.0, 0.0])
                fromto = [*(start - mid), 0.0, *(end - mid), 0.0]
            body.add(
                "geom",
                name=f"rod{i}",
                type="capsule",
                fromto=fromto,
                size=[self.sc.mujoco.rod_radius],
                material="rod",
                contype=ENVIRONMENT_CONTACT[0],
                conaffinity=ENVIRONMENT_CONTACT[1],
            )

    def _mocap(self, kind: str, i: int, pos: list[float], quat: list[float]) -> Any:
        """The mocap body of a moving obstacle (:mod:`mm_mujoco.sim.moving`), at its pose at t = 0."""
        return self.root.worldbody.add("body", name=moving.body_name(kind, i), mocap=True, pos=pos, quat=quat)

    # ------------------------------------------------------------------ robot
    def _chassis(self) -> Any:
        sc, h = self.sc, self.h
        half_l, half_b = sc.platform_length / 2, sc.platform_width / 2
        body = self.platform.add_chassis(self)
        box_centre = 0.5 * (h.chassis_bottom + h.chassis_top) - h.wheel
        box_half = 0.5 * (h.chassis_top - h.chassis_bottom)
        body.add(
            "geom",
            name=names.CHASSIS_BOX,
            type="box",
            pos=[0, 0, box_centre],
            size=[half_l, half_b, box_half],
            mass=sc.mujoco.chassis_mass,
            material="chassis",
            contype=ROBOT_CONTACT[0],
            conaffinity=ROBOT_CONTACT[1],
        )
        body.add("site", name=names.REAR_AXLE, pos=[-half_l, 0, 0], size=[0.05], rgba=[1, 1, 0, 1])
        body.add(
            "site", name=names.ARM_BASE, pos=[half_l, 0, h.arm - h.wheel], size=[0.05], rgba=[1, 1, 0, 1]
        )
        self._disc(body, 0, [0.0, 0.0, h.chassis_top - h.wheel + 0.01])
        body.add(
            "camera", name=names.TRACK, mode="track", pos=[0, 0, 14.0], xyaxes=[1, 0, 0, 0, 1, 0], fovy=45.0
        )
        eye, look = np.array([-8.0, 0.0, 5.0]), np.array([3.0, 0.0, 0.5])
        body.add(
            "camera", name=names.CHASE, mode="fixed", pos=eye.tolist(), xyaxes=_xyaxes(eye, look), fovy=50.0
        )
        return body

    def _disc(self, body: Any, m: int, pos: list[float]) -> None:
        body.add(
            "geom",
            name=names.disc(m),
            type="cylinder",
            pos=pos,
            size=[self.sc.radii[m], 0.004],
            material="disc",
            group=self.disc_group,
            mass=0,
            contype=VISUAL[0],
            conaffinity=VISUAL[1],
        )

    def _arm(self, chassis: Any) -> None:
        sc, s, h = self.sc, self.sc.mujoco, self.h
        n = sc.n
        limits = [(-math.pi / 2, math.pi / 2)] + [(-math.pi, math.pi)] * (n - 1)  # S_{2n−1}; S_{2m−2}
        parent, pos = chassis, [sc.platform_length / 2, 0.0, h.arm - h.wheel]
        for k in range(1, n + 1):
            ell = float(sc.links[k - 1])
            body = parent.add("body", name=names.link(k), pos=pos)
            joint = body.add(
                "joint",
                name=names.joint(k),
                type="hinge",
                axis=[0, 0, 1],
                range=list(limits[k - 1]),
                armature=ARMATURE,
            )
            self.qpos.append(float(sc.initial_state[2 + k]))
            self.qvel.append(float(self.init.arm_rates[k - 1]))
            half = capsule_half_length(sc, k)
            body.add(
                "geom",
                name=names.link(k),
                type="capsule",
                size=[s.link_radius],
                fromto=[ell / 2 - half, 0, 0, ell / 2 + half, 0, 0],
                density=s.link_density,
                material="link",
                contype=ROBOT_CONTACT[0],
                conaffinity=ROBOT_CONTACT[1],
            )
            body.add(
                "geom",
                name=f"hub{k}",
                type="cylinder",
                size=[1.4 * s.link_radius, 1.2 * s.link_radius],
                material="hub",
                mass=0,
                contype=0,
                conaffinity=0,
                group=1,
            )
            self._disc(body, k, [ell / 2, 0.0, -s.link_radius - 0.01])
            self.platform.add_arm_actuator(self, k, joint)
            parent, pos = body, [ell, 0.0, 0.0]
        parent.add(
            "site", name=names.EE, pos=[float(sc.links[-1]), 0, 0], size=[0.06], material="ee", group=1
        )

    def tyre(self, body: Any, name: str, pos: np.ndarray) -> None:
        w = _TYRE_HALF_WIDTH
        body.add(
            "geom",
            name=name,
            type="cylinder",
            size=[self.sc.mujoco.wheel_radius],
            fromto=[pos[0], pos[1] - w, pos[2], pos[0], pos[1] + w, pos[2]],
            material="tyre",
            mass=0,
            contype=0,
            conaffinity=0,
            group=1,
        )

    def _sensors(self) -> None:
        sensor = self.root.sensor
        sensor.add("velocimeter", name=names.REAR_AXLE_VEL, site=names.REAR_AXLE)
        sensor.add("frameangvel", name=names.CHASSIS_ANGVEL, objtype="body", objname=names.CHASSIS)
        sensor.add(
            "contact",
            name=names.ROBOT_CONTACTS,
            subtree1=names.CHASSIS,
            body2=names.ENVIRONMENT,
            data="found",
            reduce="none",
            num=1,
        )
        for kind, i in self.moving:  # right after robot_contacts: consecutive sensordata
            body = moving.body_name(kind, i)
            sensor.add(
                "contact",
                name=moving.contact_sensor_name(body),
                subtree1=names.CHASSIS,
                body2=body,
                data="found",
                reduce="none",
                num=1,
            )


class _InitialMotion:
    """The initial state as rigid-body positions and velocities of chassis and wheels."""

    def __init__(self, sc: Scenario) -> None:
        n = sc.n
        x0 = model_of(sc).initial_paper_state(sc)  # ω0 the yaw rate for every model
        self.sc = sc
        self.theta0 = float(x0[2])
        self.v0 = float(x0[n + 3])
        self.omega0 = float(x0[n + 4])
        self.arm_rates = x0[n + 5 :]  # ω1..ωn
        heading = np.array([math.cos(self.theta0), math.sin(self.theta0)])
        normal = np.array([-heading[1], heading[0]])
        self.centre = body_centres(np.ascontiguousarray(x0[: n + 3]), sc.params.lengths)[0]
        self.rear = self.centre - 0.5 * sc.platform_length * heading
        self.rear_velocity = self.v0 * heading
        self.centre_velocity = self.rear_velocity + self.omega0 * 0.5 * sc.platform_length * normal

    def wheel_spins(self, steer: tuple[float, float]) -> dict[str, float]:
        """Rolling rates [rad/s] of each wheel about its axle for the initial platform motion."""
        out = {}
        radius = self.sc.mujoco.wheel_radius
        half_l = self.sc.platform_length / 2
        for name, offset in wheel_offsets(self.sc).items():
            rel = offset[:2] + [half_l, 0.0]  # from the rear axle, chassis frame
            velocity = np.array([self.v0 - self.omega0 * rel[1], self.omega0 * rel[0]])
            angle = 0.0 if name.startswith("rear") else steer[0 if name.endswith("left") else 1]
            out[name] = float(velocity @ [math.cos(angle), math.sin(angle)]) / radius
        return out


def build_model(
    scenario: Scenario, platform: Platform | str | None = None, discs: bool = False
) -> mjcf.RootElement:
    """The MJCF tree of a scenario's robot, workspace and obstacles (see the module doc).

    Args:
        scenario: a resolved scenario (geometry, obstacles, ``scenario.mujoco`` settings).
        platform: ``wheeled`` (car on wheel contacts) or ``ideal`` (planar joints, no slip), an object
            or its name; None takes the scenario's ``mujoco.platform``.
        discs: show the protective discs (group :data:`VISIBLE_DISC_GROUP`); otherwise they are
            present but hidden (group :data:`DISC_GROUP`).

    Raises:
        ConfigError: unknown platform, or mujoco settings that leave no room for the chassis.
    """
    return _Builder(scenario, resolve_platform(scenario, platform), discs).build()


def model_xml(scenario: Scenario, platform: Platform | str | None = None, discs: bool = False) -> str:
    """One self-contained MJCF document (meshes inline, builtin textures only)."""
    root = build_model(scenario, platform, discs)
    if root.get_assets():
        raise RuntimeError("the model refers to asset files; it must be self-contained")
    return root.to_xml_string()


def compile_model(
    scenario: Scenario, platform: Platform | str | None = None, discs: bool = False
) -> mujoco.MjModel:
    """The compiled MjModel (the one place a generated tree becomes a model)."""
    return compile_xml(model_xml(scenario, platform, discs))


def compile_xml(xml: str) -> mujoco.MjModel:
    """Compile generated MJCF; MuJoCo's refusal (geometry too small to build, say) is bad input.

    Raises:
        ConfigError: one line with MuJoCo's reason and the element it names.
    """
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
        reason = lines[0].removeprefix("Error: ") if lines else "unknown error"
        element = next(
            (m.group(1) for line in lines[1:] if (m := re.search(r"Element name '([^']*)'", line))), ""
        )
        at = f" (element '{element}')" if element else ""
        raise ConfigError(f"model: MuJoCo cannot compile the scenario: {reason}{at}; check sizes") from None


def bundled_model_files() -> dict[str, tuple[str, str]]:
    """``models/`` file name → (bundled config name, platform), for every bundled config the
    builder models (not those with moving obstacles, which it refuses)."""
    from importlib import resources

    from mm_mujoco.config.load import bundled_config_path, load_scenario

    configs = sorted(
        p.name for p in resources.files("mm_mujoco").joinpath("configs").iterdir() if p.name.endswith(".yaml")
    )
    configs = [name for name in configs if not load_scenario(bundled_config_path(name)).moving]
    return {
        f"{Path(name).stem}_{platform}.xml": (name, platform) for name in configs for platform in PLATFORMS
    }


def regenerate_models(directory: str | Path | None = None) -> list[Path]:
    """Write the generated model of every bundled config and platform into ``directory``.

    Defaults to the source checkout's ``models/``; returns the written paths.
    """
    from mm_mujoco.config.load import bundled_config_path, load_scenario

    out = Path(directory) if directory is not None else Path(__file__).resolve().parents[2] / "models"
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for filename, (config, platform) in bundled_model_files().items():
        scenario = load_scenario(bundled_config_path(config))
        path = out / filename
        path.write_text(model_xml(scenario, platform))
        written.append(path)
    return written
