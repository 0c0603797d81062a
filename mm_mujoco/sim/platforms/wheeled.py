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

The bounds hold for the measured speeds, not only for the references (|v_ref| < v_max and
|ω_ref,k| < ωk_max by the controller's barrier): each loop's command saturates so that its
physical speed stays under the bound less :data:`BOUND_MARGIN`. The drive torque pushes no
further once the measured v0 is at that cap, and brakes past it; each rear wheel's torque, too,
once its rim speed less its share ω0 b0/2 of the turn is at the cap (an unloaded wheel, lifted
by a bounce, would otherwise spin up under the shared drive torque and throw the car past v_max
when it lands). An arm servo's command is held where the command plus
the servo's last tracking offset (measured ω_k minus the last command) is at the bound. The
margin covers the one-step jumps of the measured speeds the wheel-ground contacts cause (up to
≈ 0.04 m/s in v0 and 0.012 rad/s in ω1 while the drive pushes). Like the arm's, the drive's
reference waits for the car: v_ref is kept within the drive's reach of the measured v0 (the
speed error at which its feedback alone saturates both rear wheels), so a traction-limited
car is never steered from speeds it does not have.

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
BOUND_MARGIN = 2e-2  # the drive and the arm servos saturate at this fraction under v_max, ωk_max
SPIN_DEADBEAT = 0.5  # a free rear wheel's rim-speed excess removed per physics step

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
    spin_left: int  # dof address of the rear wheels' spin joints
    spin_right: int
    spin_gain: float  # [N m s/m] rim-speed governor: torque per m/s of rim speed under the cap
    speed_gain: float  # [N m s/m] axle-speed governor: torque per m/s of v0 under the cap
    speed_reach: float  # [m/s] v_ref kept this close to the measured v0 (the drive's reach)
    speed_cap: float  # [m/s] v_max (1 − BOUND_MARGIN)
    arm_cap: np.ndarray  # (n,) [rad/s] ωk_max (1 − BOUND_MARGIN)


REFERENCE = np.dtype(
    [
        ("v_ref", np.float64),
        ("w_ref", np.float64),
        ("steer", np.float64),
        ("kappa", np.float64),
        ("turn_limited", np.int64),
    ],
    align=True,
)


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
        builder.root.actuator.add(
            "velocity",
            name=names.arm_actuator(k),
            joint=joint,
            kv=s.arm_kv,
            forcerange=[-s.arm_torque_max, s.arm_torque_max],
        )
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
                parent.add(
                    "joint",
                    name=f"steer_{side}",
                    type="hinge",
                    axis=[0, 0, 1],
                    range=[-limit, limit],
                    armature=ARMATURE,
                )
                builder.qpos.append(steer[0] if side == "left" else steer[1])
                builder.qvel.append(0.0)
                offset = np.zeros(3)
            wheel = parent.add("body", name=wheel_body(name), pos=offset.tolist())
            wheel.add("joint", name=spin_joint(name), type="hinge", axis=[0, 1, 0], armature=ARMATURE)
            builder.qpos.append(0.0)
            builder.qvel.append(spins[name])
            wheel.add(
                "geom",
                name=wheel_body(name),
                type="sphere",
                size=[s.wheel_radius],
                mass=s.wheel_mass,
                friction=[s.friction, 0.005, 0.0001],
                solref=[s.contact_timeconst, 1.0],
                condim=3,
                group=COLLISION_GROUP,
                contype=WHEEL_CONTACT[0],
                conaffinity=WHEEL_CONTACT[1],
            )
            builder.tyre(wheel, f"tyre_{name}", np.zeros(3))
        for actuator, side in zip(DRIVE, ("left", "right"), strict=True):
            builder.root.actuator.add(
                "motor",
                name=actuator,
                joint=spin_joint(f"rear_{side}"),
                ctrlrange=[-s.wheel_torque_max, s.wheel_torque_max],
            )
            builder.ctrl.append(0.0)
        for actuator, angle in zip(STEER, steer, strict=True):
            builder.root.actuator.add(
                "position", name=actuator, joint=actuator, kp=STEER_KP, kv=STEER_KV, ctrlrange=[-limit, limit]
            )
            builder.ctrl.append(float(angle))

    # ---------------------------------------------------------------- control loop
    def kernel_model(self, model: Any, data: Any, scenario: Scenario) -> WheeledModel:
        s = scenario.mujoco
        drive_l, drive_r, steer_l, steer_r = (model.actuator(name).id for name in (*DRIVE, *STEER))
        return WheeledModel(
            model.body(names.CHASSIS).id,
            drive_l,
            drive_r,
            steer_l,
            steer_r,
            float(s.timestep),
            float(scenario.platform_length),
            float(scenario.platform_width),
            max_curvature(scenario),
            STEER_SPEED_FLOOR,
            float(s.steer_rate),
            _effective_mass(model),
            float(s.wheel_radius),
            _rear_wheel_torque_limit(model, data, scenario),
            float(s.drive_time_constant),
            float(s.arm_torque_max),
            float(s.arm_kv),
            LATERAL_GRIP * s.friction * -model.opt.gravity[2],
            _spin_dof(model, "rear_left"),
            _spin_dof(model, "rear_right"),
            _spin_gain(model, float(s.timestep)),
            _speed_gain(model, scenario),
            _speed_reach(model, data, scenario),
            float(scenario.v_max) * (1.0 - BOUND_MARGIN),
            np.asarray(scenario.omega_max, dtype=np.float64) * (1.0 - BOUND_MARGIN),
        )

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


def _speed_gain(model: Any, scenario: Scenario) -> float:
    """Axle-speed governor gain [N m s/m] per rear wheel: the car on the ground loses SPIN_DEADBEAT
    of its speed over the cap in one physics step."""
    s = scenario.mujoco
    return SPIN_DEADBEAT * _effective_mass(model) * float(s.wheel_radius) / (2.0 * float(s.timestep))


def _speed_reach(model: Any, data: Any, scenario: Scenario) -> float:
    """[m/s] the speed error at which the drive's feedback alone saturates both rear wheels:
    2 τ_lim τ_drive / (r m_eff)."""
    s = scenario.mujoco
    limit = _rear_wheel_torque_limit(model, data, scenario)
    return 2.0 * limit * float(s.drive_time_constant) / (float(s.wheel_radius) * _effective_mass(model))


def _spin_dof(model: Any, wheel: str) -> int:
    return int(model.joint(spin_joint(wheel)).dofadr[0])


def _spin_inertia(model: Any, wheel: str) -> float:
    """A wheel's inertia about its spin axis, armature included [kg m²]."""
    return float(model.body(wheel_body(wheel)).inertia[1] + model.dof_armature[_spin_dof(model, wheel)])


def _spin_gain(model: Any, h: float) -> float:
    """Rim-speed governor gain [N m s/m]: a rear wheel off the ground loses SPIN_DEADBEAT of its
    rim speed over the cap in one physics step h (the torque acts explicitly: at most 1)."""
    wheel = "rear_left"
    radius = float(model.geom(wheel_body(wheel)).size[0])
    return SPIN_DEADBEAT * _spin_inertia(model, wheel) / (radius * h)


def _effective_mass(model: Any) -> float:
    """Robot mass plus the wheels' rolling inertia I/r² [kg] (for the drive feed-forward)."""
    mass = float(model.body_subtreemass[model.body(names.CHASSIS).id])
    for name in WHEEL_NAMES:
        mass += _spin_inertia(model, name) / model.geom(wheel_body(name)).size[0] ** 2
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
    _unwind(pm, ref, state[n + 3])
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
    _drive(pm, lay, views, sat, u[0], v_ref, state[n + 3])
    _arm_servos(pm, ps, lay, ctrl, act_force, sat, state, u, n + 5, 2)


@njit(cache=True)
def _unwind(pm, ref, v):
    """v_ref kept within the drive's reach of the measured v0 (no wind-up: a reference the
    traction-limited car cannot follow would drive the controller from speeds it does not have)."""
    reach = pm.speed_reach
    ref.v_ref = min(v + reach, max(v - reach, ref.v_ref))


@njit(cache=True)
def _drive(pm, lay, views, sat, u_v, v_ref, v):
    """Rear wheels: feed-forward m_eff u1 plus feedback on the rear-axle speed, shared equally,
    governed (:func:`_governed`) on the measured v0 and on each wheel's rim speed less its share
    of the turn (ω0 b0/2), clipped at the torque limit."""
    ctrl = views.ctrl
    force = pm.effective_mass * (u_v + (v_ref - v) / pm.drive_time_constant)
    torque = 0.5 * force * pm.wheel_radius
    limit = pm.torque_limit
    turn = 0.5 * pm.track * views.sensordata[lay.angvel + 2]  # the right wheel's rim speed of the turn
    axle = _governed(pm.speed_gain, pm.speed_cap, torque, v)
    for a, dof, side in ((pm.drive_left, pm.spin_left, -1.0), (pm.drive_right, pm.spin_right, 1.0)):
        rim = pm.wheel_radius * views.qvel[dof]
        governed = _governed(pm.spin_gain, pm.speed_cap, axle, rim - side * turn)
        sat[a] = abs(governed) > limit or governed != torque
        ctrl[a] = clip(governed, limit)


@njit(cache=True)
def _governed(gain, cap, torque, speed):
    """``torque`` limited so ``speed`` is driven no further past ±cap: at most ``gain`` times
    the room left under the cap (at the cap, no push; past it, a brake)."""
    return min(gain * (cap - speed), max(-gain * (cap + speed), torque))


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
        command = _servo_governed(arm, measured - ctrl[a], pm.arm_cap[k])
        ctrl[a] = command
        sat[a] = abs(act_force[a]) >= limit * (1.0 - 1e-9) or command != arm


@njit(cache=True)
def _servo_governed(command, offset, cap):
    """A velocity servo's command held where it plus the servo's tracking ``offset`` (the
    measured speed less the last command: the steady disturbance τ/kv) is at ±cap."""
    return min(cap - offset, max(-cap - offset, command))


@njit(cache=True)
def _record(pm, ps, prec, i):
    ref = ps.ref[0]
    prec.nu_ref[i, 0] = ref.v_ref
    prec.nu_ref[i, 1] = ref.w_ref
    prec.steer[i] = ref.steer


register_kernels(
    WheeledModel,
    heading=_heading,
    control_start=_control_start,
    reference=_reference,
    actuate=_actuate,
    record=_record,
)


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
    _unwind(base, ref, state[n + 3])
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
    _drive(base, lay, views, sat, u[0], ref.v_ref, state[n + 3])
    _arm_servos(base, ps, lay, ctrl, views.actuator_force, sat, state, u, n + 4, 1)


register_kernels(
    WheeledCarModel,
    heading=_car_heading,
    control_start=_car_control_start,
    reference=_car_reference,
    actuate=_car_actuate,
    record=_record,
)
