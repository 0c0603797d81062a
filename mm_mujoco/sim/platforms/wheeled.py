"""The ``wheeled`` platform: a car on four wheels in frictional contact with the ground.

A free chassis on two driven rear wheels and two steered (Ackermann) front wheels, sphere wheels
in contact with the ground; the arm joints are velocity servos. Control: a reference model for
the speeds, ν̇_ref = −(δ∘ν_ref + G)/g with G, g evaluated at the measured configuration but at the
reference speeds ν_ref (a stable filter towards −G/δ; feeding back the measured speeds instead
closes a deadbeat loop, δh = 1, through the lagging car and servos), ω_ref clamped to the
tightest turn the car can make at that speed (steering lock |v_ref| tan φ_max/ℓ0, tyre grip
a_lat/|v_ref|); Ackermann steering for the curvature ω_ref/v_ref (held while |v_ref| is below a
speed floor, rate limited), rear-wheel torques = feed-forward m u1 r/2 plus speed feedback,
clipped at the torque limit and near the friction limit; the arm by implicit joint velocity
servos tracking ω_ref,k += h u_k (kept within τ_max/kv of the measured ω_k).

The car model (``robot.model: car``) has its own steering: the front wheels follow its φ
(Ackermann per wheel for the bicycle curvature tan φ/ℓ0; φ is rate-limited by the model's own
servo, so neither the speed floor nor this platform's rate limit applies), the reference model
integrates v_ref only (ω_ref = v_ref tan φ/ℓ0 is recorded), drive and arm as above.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple, cast

import numpy as np
from numba import njit

from mm_mujoco.robot_models import model_of
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim import names
from mm_mujoco.sim.mjcf_parts import ARMATURE, COLLISION_GROUP, WHEEL_CONTACT, yaw_quat
from mm_mujoco.sim.platforms.base import FinishedLoop, ModelBuilder, Platform, clip, register_kernels
from mm_mujoco.sim.vehicle import (
    WHEEL_NAMES,
    ackermann,
    initial_curvature,
    max_curvature,
    steer_limit,
    wheel_offsets,
)

STEER_SPEED_FLOOR = 0.05  # [m/s] below |v_ref| the steering holds its last curvature
FRICTION_MARGIN = 0.9  # rear-wheel torque clipped at this fraction of μ N r
LATERAL_GRIP = 0.5  # the reference turns at most at this fraction of μ g sideways
KNUCKLE_MASS = 0.5  # [kg] steering knuckle
STEER_KP = 400.0  # [N m/rad] steering position servo
STEER_KV = 20.0  # [N m s/rad]

# element names this platform adds
FREE_JOINT = "chassis_free"
DRIVE = ("drive_left", "drive_right")  # rear-wheel motors
STEER = ("steer_left", "steer_right")  # front-wheel steering servos (and their hinges)


def wheel_body(wheel: str) -> str:
    return f"wheel_{wheel}"


def spin_joint(wheel: str) -> str:
    return f"spin_{wheel}"


class WheeledModel(NamedTuple):
    """Kernel input: addresses in the compiled model and constants."""

    chassis: int  # body id
    drive_left: int
    drive_right: int
    steer_left: int
    steer_right: int
    h: float  # [s] physics step
    wheelbase: float  # ℓ0 [m]
    track: float  # b0 [m]
    kappa_max: float  # [1/m] tightest turn
    speed_floor: float  # [m/s]
    steer_rate: float  # [rad/s]
    effective_mass: float  # [kg] with the wheels' rolling inertia
    wheel_radius: float  # [m]
    torque_limit: float  # [N m] per rear wheel
    drive_time_constant: float  # [s] rear-axle speed feedback
    arm_torque_max: float  # [N m]
    arm_kv: float  # [N m s/rad] arm velocity servo gain
    lateral_accel: float  # [m/s²] grip limit of the reference turn


REFERENCE = np.dtype(
    [("v_ref", np.float64), ("w_ref", np.float64), ("steer", np.float64), ("kappa", np.float64),
     ("turn_limited", np.int64)], align=True,
)  # fmt: skip


class WheeledState(NamedTuple):
    """The reference model and the steering, carried from step to step."""

    ref: np.ndarray  # (1,) REFERENCE: ν_ref platform speeds, bicycle steering angle, curvature, count
    arm_ref: np.ndarray  # (n,) the arm servos' velocity references


class WheeledCarModel(NamedTuple):
    """Kernel input for the car model: its type selects the car's kernels (module doc)."""

    base: WheeledModel


class WheeledRecording(NamedTuple):
    nu_ref: np.ndarray  # (T, 2) v_ref, ω_ref
    steer: np.ndarray  # (T,) bicycle steering angle [rad]


class WheeledPlatform(Platform):
    name = "wheeled"
    description = "a car: driven rear wheels and Ackermann-steered front wheels on the ground"
    extra_arrays = WheeledRecording._fields
    summary_keys = ("turn_limited_fraction",)
    gear_actuators = (*DRIVE, *STEER)
    robot_variants = {"paper": lambda pm, scenario: pm, "car": lambda pm, scenario: WheeledCarModel(pm)}

    # ---------------------------------------------------------------- MJCF
    def add_chassis(self, builder: ModelBuilder) -> Any:
        h, q0 = builder.h, builder.init
        body = builder.root.worldbody.add("body", name=names.CHASSIS, pos=[0.0, 0.0, h.wheel])
        body.add("freejoint", name=FREE_JOINT)
        builder.qpos += [*q0.centre, h.wheel, *yaw_quat(q0.theta0)]
        builder.qvel += [*q0.centre_velocity, 0.0, 0.0, 0.0, q0.omega0]
        return body

    def add_arm_actuator(self, builder: ModelBuilder, k: int, joint: Any) -> None:
        s = builder.sc.mujoco
        builder.root.actuator.add("velocity", name=names.arm_actuator(k), joint=joint, kv=s.arm_kv,
                                  forcerange=[-s.arm_torque_max, s.arm_torque_max])  # fmt: skip
        builder.ctrl.append(float(builder.init.arm_rates[k - 1]))

    def add_running_gear(self, builder: ModelBuilder, chassis: Any) -> None:
        sc, s = builder.sc, builder.sc.mujoco
        limit = steer_limit(sc)
        steer = ackermann(initial_curvature(sc), sc.platform_length, sc.platform_width)
        spins = builder.init.wheel_spins(steer)
        for name, offset in wheel_offsets(sc).items():
            parent = chassis
            if name.startswith("front"):
                side = name.split("_")[1]
                parent = chassis.add("body", name=f"knuckle_{side}", pos=offset.tolist())
                parent.add("inertial", pos=[0, 0, 0], mass=KNUCKLE_MASS, diaginertia=[0.01] * 3)
                parent.add("joint", name=f"steer_{side}", type="hinge", axis=[0, 0, 1],
                           range=[-limit, limit], armature=ARMATURE)  # fmt: skip
                builder.qpos.append(steer[0] if side == "left" else steer[1])
                builder.qvel.append(0.0)
                offset = np.zeros(3)
            wheel = parent.add("body", name=wheel_body(name), pos=offset.tolist())
            wheel.add("joint", name=spin_joint(name), type="hinge", axis=[0, 1, 0], armature=ARMATURE)
            builder.qpos.append(0.0)
            builder.qvel.append(spins[name])
            wheel.add("geom", name=wheel_body(name), type="sphere", size=[s.wheel_radius],
                      mass=s.wheel_mass, friction=[s.friction, 0.005, 0.0001],
                      solref=[s.contact_timeconst, 1.0], condim=3, group=COLLISION_GROUP,
                      contype=WHEEL_CONTACT[0], conaffinity=WHEEL_CONTACT[1])  # fmt: skip
            builder.tyre(wheel, f"tyre_{name}", np.zeros(3))
        for actuator, side in zip(DRIVE, ("left", "right"), strict=True):
            builder.root.actuator.add("motor", name=actuator, joint=spin_joint(f"rear_{side}"),
                                      ctrlrange=[-s.wheel_torque_max, s.wheel_torque_max])  # fmt: skip
            builder.ctrl.append(0.0)
        for actuator, angle in zip(STEER, steer, strict=True):
            builder.root.actuator.add("position", name=actuator, joint=actuator, kp=STEER_KP,
                                      kv=STEER_KV, ctrlrange=[-limit, limit])  # fmt: skip
            builder.ctrl.append(float(angle))

    # ---------------------------------------------------------------- control loop
    def kernel_model(self, model: Any, data: Any, scenario: Scenario) -> WheeledModel:
        s = scenario.mujoco
        drive_l, drive_r, steer_l, steer_r = (model.actuator(name).id for name in (*DRIVE, *STEER))
        return WheeledModel(
            model.body(names.CHASSIS).id, drive_l, drive_r, steer_l, steer_r, float(s.timestep),
            float(scenario.platform_length),
            float(scenario.platform_width), max_curvature(scenario), STEER_SPEED_FLOOR,
            float(s.steer_rate), _effective_mass(model), float(s.wheel_radius),
            _rear_wheel_torque_limit(model, data, scenario), float(s.drive_time_constant),
            float(s.arm_torque_max), float(s.arm_kv),
            LATERAL_GRIP * s.friction * -model.opt.gravity[2],
        )  # fmt: skip

    def kernel_state(self, model: Any, scenario: Scenario) -> WheeledState:
        n, x0 = scenario.n, model_of(scenario).initial_paper_state(scenario)
        ref = np.zeros(1, REFERENCE)
        kappa, turn = initial_curvature(scenario), abs(x0[n + 3]) * max_curvature(scenario)
        ref["v_ref"] = x0[n + 3]
        ref["w_ref"] = np.clip(x0[n + 4], -turn, turn)
        ref["kappa"] = kappa
        ref["steer"] = math.atan(scenario.platform_length * kappa)
        return WheeledState(ref, x0[n + 5 :].copy())

    def allocate_recording(self, capacity: int) -> WheeledRecording:
        return WheeledRecording(np.empty((capacity, 2)), np.empty(capacity))

    def set_reference(self, ps: NamedTuple, nu_ref: tuple[float, float]) -> None:
        ref = cast(WheeledState, ps).ref
        ref["v_ref"], ref["w_ref"] = nu_ref

    def summary(self, loop: FinishedLoop, steps: int) -> dict[str, Any]:
        """``turn_limited_fraction``: steps with ω_ref clamped to the car's tightest turn."""
        ref = cast(WheeledState, loop.pstate).ref
        return {"turn_limited_fraction": ref["turn_limited"][0] / max(steps, 1)}


def _rear_wheel_torque_limit(model: Any, data: Any, scenario: Scenario) -> float:
    """min(torque limit, margin × μ × static rear-wheel load × r) [N m] per rear wheel."""
    s = scenario.mujoco
    chassis = model.body(names.CHASSIS).id
    mass = model.body_subtreemass[chassis]
    rear = data.site(names.REAR_AXLE).xpos[:2]
    heading = data.xmat[chassis].reshape(3, 3)[:2, 0]
    com_ahead = float((data.subtree_com[chassis][:2] - rear) @ heading)
    gravity = -model.opt.gravity[2]
    rear_load = mass * gravity * (1.0 - com_ahead / scenario.platform_length) / 2
    return float(min(s.wheel_torque_max, FRICTION_MARGIN * s.friction * rear_load * s.wheel_radius))


def _effective_mass(model: Any) -> float:
    """Robot mass plus the wheels' rolling inertia I/r² [kg] (for the drive feed-forward)."""
    mass = float(model.body_subtreemass[model.body(names.CHASSIS).id])
    for name in WHEEL_NAMES:
        body = model.body(wheel_body(name))
        joint = model.joint(spin_joint(name))
        spin_inertia = body.inertia[1] + model.dof_armature[joint.dofadr[0]]
        mass += float(spin_inertia) / model.geom(wheel_body(name)).size[0] ** 2
    return mass


# ---------------------------------------------------------------- kernels
@njit(cache=True)
def _heading(pm, views, prev):
    """Chassis yaw from its rotation matrix, unwrapped to the branch nearest ``prev``."""
    xmat = views.xmat
    b = pm.chassis
    yaw = math.atan2(xmat[b, 3], xmat[b, 0])
    return yaw + 2.0 * math.pi * round((prev - yaw) / (2.0 * math.pi))


@njit(cache=True)
def _control_start(pm, ps, start):
    """The speeds of the reference model, at the measured configuration."""
    ref = ps.ref[0]
    n3 = start.shape[0] - ps.arm_ref.shape[0] - 2
    start[n3] = ref.v_ref
    start[n3 + 1] = ref.w_ref
    start[n3 + 2 :] = ps.arm_ref


@njit(cache=True)
def _reference(pm, ps, u):
    """ν_ref += h (u1, u2), ω_ref within the tightest turn at that speed; count the clamps.

    The turn is limited by the steering lock, |ω_ref| ≤ |v_ref| κ_max, and by tyre grip,
    |ω_ref| ≤ a_lat/|v_ref| (lateral acceleration v ω).
    """
    ref = ps.ref[0]
    h = pm.h
    v_ref = ref.v_ref + h * u[0]
    w_ref = ref.w_ref + h * u[1]
    speed = abs(v_ref)
    limit = speed * pm.kappa_max
    if speed * limit > pm.lateral_accel:
        limit = pm.lateral_accel / speed
    ref.v_ref = v_ref
    ref.w_ref = clip(w_ref, limit)
    ref.turn_limited += abs(w_ref) > limit


@njit(cache=True)
def _actuate(pm, ps, m_addr, d_addr, lay, views, state, u, sat):
    """Ackermann steering towards κ = ω_ref/v_ref, rear-wheel torques for v_ref, arm servos."""
    ctrl, act_force = views.ctrl, views.actuator_force
    ref = ps.ref[0]
    n = lay.n
    h = pm.h
    v_ref, w_ref = ref.v_ref, ref.w_ref
    # steering: hold the curvature while v_ref is near zero (no lock-to-lock flips), rate limit
    if abs(v_ref) >= pm.speed_floor:
        ref.kappa = w_ref / v_ref
    wheelbase = pm.wheelbase
    target = math.atan(wheelbase * ref.kappa)
    step = pm.steer_rate * h
    change = target - ref.steer
    ref.steer += clip(change, step)
    left, right = ackermann(math.tan(ref.steer) / wheelbase, wheelbase, pm.track)
    sl, sr = pm.steer_left, pm.steer_right
    ctrl[sl] = left
    ctrl[sr] = right
    rate_limited = abs(change) > step
    sat[sl] = rate_limited
    sat[sr] = rate_limited
    _drive(pm, ctrl, sat, u[0], v_ref, state[n + 3])
    _arm_servos(pm, ps, lay, ctrl, act_force, sat, state, u, n + 5, 2)


@njit(cache=True)
def _drive(pm, ctrl, sat, u_v, v_ref, v):
    """Rear wheels: feed-forward m_eff u1 plus feedback on the rear-axle speed, shared equally."""
    force = pm.effective_mass * (u_v + (v_ref - v) / pm.drive_time_constant)
    torque = 0.5 * force * pm.wheel_radius
    limit = pm.torque_limit
    for a in (pm.drive_left, pm.drive_right):
        sat[a] = abs(torque) > limit
        ctrl[a] = clip(torque, limit)


@njit(cache=True)
def _arm_servos(pm, ps, lay, ctrl, act_force, sat, state, u, omega_at, u_at):
    """Arm: implicit velocity servos on the reference ω_ref += h u (a steady disturbance torque
    costs a velocity offset τ/kv, not an acceleration error), ω_ref kept within the force
    limit's reach of the measured ω (no wind-up); saturation seen in the last step's force.
    ω_k sits at ``state[omega_at + k]``, its u at ``u[u_at + k]`` (the model's layout)."""
    h = pm.h
    limit = pm.arm_torque_max
    reach = limit / pm.arm_kv
    for k in range(lay.n):
        a = lay.arm_act[k]
        measured = state[omega_at + k]
        arm = ps.arm_ref[k] + h * u[u_at + k]
        arm = min(measured + reach, max(measured - reach, arm))
        ps.arm_ref[k] = arm
        ctrl[a] = arm
        sat[a] = abs(act_force[a]) >= limit * (1.0 - 1e-9)


@njit(cache=True)
def _record(pm, ps, prec, i):
    ref = ps.ref[0]
    prec.nu_ref[i, 0] = ref.v_ref
    prec.nu_ref[i, 1] = ref.w_ref
    prec.steer[i] = ref.steer


register_kernels(WheeledModel, heading=_heading, control_start=_control_start, reference=_reference,
                 actuate=_actuate, record=_record)  # fmt: skip


# ---------------------------------------------------------------- kernels of the car model
@njit(cache=True)
def _car_heading(pm, views, prev):
    return _heading(pm.base, views, prev)


@njit(cache=True)
def _car_control_start(pm, ps, start):
    """The reference speeds (v_ref, the arm's) in the car's state (v0, ω1..ωn, φ, σ)."""
    n = ps.arm_ref.shape[0]
    n3 = start.shape[0] - n - 3
    start[n3] = ps.ref[0].v_ref
    start[n3 + 1 : n3 + 1 + n] = ps.arm_ref


@njit(cache=True)
def _car_reference(pm, ps, u):
    """v_ref += h u1 (the car turns by φ, not by a reference yaw rate)."""
    ref = ps.ref[0]
    ref.v_ref = ref.v_ref + pm.base.h * u[0]


@njit(cache=True)
def _car_actuate(pm, ps, m_addr, d_addr, lay, views, state, u, sat):
    """Front wheels at the car model's φ (Ackermann), rear-wheel torques for v_ref, arm servos."""
    base, ref, n = pm.base, ps.ref[0], lay.n
    ctrl = views.ctrl
    phi = state[-2]
    kappa = math.tan(phi) / base.wheelbase
    ref.steer = phi
    ref.kappa = kappa
    ref.w_ref = ref.v_ref * kappa
    left, right = ackermann(kappa, base.wheelbase, base.track)
    ctrl[base.steer_left] = left
    ctrl[base.steer_right] = right
    sat[base.steer_left] = False  # the model's servo limits the rate, never this platform
    sat[base.steer_right] = False
    _drive(base, ctrl, sat, u[0], ref.v_ref, state[n + 3])
    _arm_servos(base, ps, lay, ctrl, views.actuator_force, sat, state, u, n + 4, 1)


register_kernels(WheeledCarModel, heading=_car_heading, control_start=_car_control_start,
                 reference=_car_reference, actuate=_car_actuate, record=_record)  # fmt: skip
