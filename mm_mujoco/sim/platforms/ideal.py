"""The ``ideal`` platform: the paper's no-sideslip kinematics held exactly by inverse dynamics.

The chassis moves on joints x, y (the rear axle) and yaw about the rear axle; wheels are drawn,
not simulated. The desired accelerations are u for yaw and arm and, for the rear axle (x, y),
the acceleration that brings its velocity to (v0 + h u1) e(θ0 + h ω0') after the step
(ω0' = ω0 + h u2): the no-sideslip constraint (eq. 1) held exactly per step. The forces are
τ = M q̈_des + c(q, q̇) − f_passive from the mass matrix and bias forces ``mj_step1`` computed
(what ``mj_inverse`` returns for this contact-free model, without a second collision pass); arm
torques beyond their limit are clipped and the remaining joints re-solved around them.

The car model (``robot.model: car``) has no ω0: the yaw rate after the step is the car's own,
ω0' = v0' tan φ / ℓ0 with φ the model's steering angle, and the yaw joint is driven to it.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from mm_mujoco.scenario import Scenario
from mm_mujoco.sim import names
from mm_mujoco.sim.mjlib import mj_fullM
from mm_mujoco.sim.platforms.base import ModelBuilder, Platform, clip, register_kernels
from mm_mujoco.sim.vehicle import wheel_offsets

# element names this platform adds
X_JOINT, Y_JOINT, YAW_JOINT = "platform_x", "platform_y", "platform_yaw"
X_ACTUATOR, Y_ACTUATOR, YAW_ACTUATOR = "force_x", "force_y", "torque_yaw"


class IdealModel(NamedTuple):
    """Kernel input: addresses in the compiled model and constants."""

    yaw_qpos: int
    x_dof: int
    y_dof: int
    yaw_dof: int
    act_x: int
    act_y: int
    act_yaw: int
    h: float  # [s] physics step
    arm_torque_max: float  # [N m]


class IdealState(NamedTuple):
    """Scratch of the inverse dynamics (no state carries over between steps)."""

    qacc: np.ndarray  # (nv,) desired accelerations
    force: np.ndarray  # (nv,) generalised forces τ
    mass: np.ndarray  # (nv, nv) M


class IdealCarModel(NamedTuple):
    """Kernel input for the car model: its type selects the car's kernels (module doc)."""

    base: IdealModel
    wheelbase: float  # ℓ0 [m]


class IdealRecording(NamedTuple):
    """No arrays beyond the common ones."""


class IdealPlatform(Platform):
    name = "ideal"
    description = "the chassis on planar joints (x, y, yaw), no sideslip by inverse dynamics"
    gear_actuators = (X_ACTUATOR, Y_ACTUATOR, YAW_ACTUATOR)
    robot_variants = {
        "paper": lambda pm, scenario: pm,
        "car": lambda pm, scenario: IdealCarModel(pm, float(scenario.platform_length)),
    }

    # ---------------------------------------------------------------- MJCF
    def add_chassis(self, builder: ModelBuilder) -> Any:
        # slides move the rear axle (the hinge anchor), so qpos x, y = rear-axle position
        half_l, q0 = builder.sc.platform_length / 2, builder.init
        body = builder.root.worldbody.add("body", name=names.CHASSIS, pos=[half_l, 0.0, builder.h.wheel])
        for axis, name in (([1, 0, 0], X_JOINT), ([0, 1, 0], Y_JOINT)):
            body.add("joint", name=name, type="slide", axis=axis)
        body.add("joint", name=YAW_JOINT, type="hinge", axis=[0, 0, 1], pos=[-half_l, 0, 0])
        builder.qpos += [*q0.rear, q0.theta0]
        builder.qvel += [*q0.rear_velocity, q0.omega0]
        return body

    def add_arm_actuator(self, builder: ModelBuilder, k: int, joint: Any) -> None:
        limit = builder.sc.mujoco.arm_torque_max
        builder.root.actuator.add("motor", name=names.arm_actuator(k), joint=joint,
                                  ctrlrange=[-limit, limit])  # fmt: skip
        builder.ctrl.append(0.0)

    def add_running_gear(self, builder: ModelBuilder, chassis: Any) -> None:
        for name, offset in wheel_offsets(builder.sc).items():
            builder.tyre(chassis, f"tyre_{name}", offset)
        for actuator, joint in ((X_ACTUATOR, X_JOINT), (Y_ACTUATOR, Y_JOINT), (YAW_ACTUATOR, YAW_JOINT)):
            builder.root.actuator.add("motor", name=actuator, joint=joint)
        builder.ctrl += [0.0, 0.0, 0.0]

    # ---------------------------------------------------------------- control loop
    def kernel_model(self, model: Any, data: Any, scenario: Scenario) -> IdealModel:
        def dof(name: str) -> int:
            return int(model.joint(name).dofadr[0])

        return IdealModel(
            int(model.joint(YAW_JOINT).qposadr[0]), dof(X_JOINT), dof(Y_JOINT), dof(YAW_JOINT),
            model.actuator(X_ACTUATOR).id, model.actuator(Y_ACTUATOR).id,
            model.actuator(YAW_ACTUATOR).id, float(scenario.mujoco.timestep),
            float(scenario.mujoco.arm_torque_max),
        )  # fmt: skip

    def kernel_state(self, model: Any, scenario: Scenario) -> IdealState:
        return IdealState(np.zeros(model.nv), np.zeros(model.nv), np.zeros((model.nv, model.nv)))

    def allocate_recording(self, capacity: int) -> IdealRecording:
        return IdealRecording()


@njit(cache=True)
def _heading(pm, views, prev):
    return views.qpos[pm.yaw_qpos]


@njit(cache=True)
def _control_start(pm, ps, start):
    """The controller starts from the measured speeds (no reference model)."""


@njit(cache=True)
def _reference(pm, ps, u):
    """No reference model: u is applied as it is."""


@njit(cache=True)
def _actuate(pm, ps, m_addr, d_addr, lay, views, state, u, sat):
    """Inverse dynamics τ = M q̈_des + c − f_passive for the no-sideslip platform and the arm.

    Arm torques beyond the limit are fixed at it and the other accelerations kept: the forces on
    the free joints F then follow from M_FF a_F + M_FS a_S = τ_F − c_F with the saturated joints'
    accelerations a_S = M_SS⁻¹ (τ_S − c_S − M_SF a_F) (so the platform keeps rolling without slip).
    """
    n = lay.n
    h = pm.h
    v_next = state[n + 3] + h * u[0]
    w_next = state[n + 4] + h * u[1]
    _platform_qacc(pm, ps, views, state[2], v_next, w_next, u[1])
    for k in range(n):
        ps.qacc[lay.arm_dof[k]] = u[2 + k]
    _apply_forces(pm, ps, m_addr, d_addr, lay, views, sat)


@njit(cache=True)
def _platform_qacc(pm, ps, views, theta0, v_next, w_next, yaw_acc):
    """q̈_des of the platform joints (the others 0): the rear axle to v' e(θ0 + h ω0') after the
    step, the yaw at ``yaw_acc``."""
    qvel, qacc, h = views.qvel, ps.qacc, pm.h
    qacc[:] = 0.0
    heading = theta0 + h * w_next
    dx, dy = pm.x_dof, pm.y_dof
    qacc[dx] = (v_next * math.cos(heading) - qvel[dx]) / h
    qacc[dy] = (v_next * math.sin(heading) - qvel[dy]) / h
    qacc[pm.yaw_dof] = yaw_acc


@njit(cache=True)
def _apply_forces(pm, ps, m_addr, d_addr, lay, views, sat):
    """τ = M q̈_des + c − f_passive into ctrl, arm torques held at their limit (module doc)."""
    ctrl, bias, passive = views.ctrl, views.qfrc_bias, views.qfrc_passive
    qacc, force, mass = ps.qacc, ps.force, ps.mass
    n = lay.n
    nv = qacc.shape[0]
    dx, dy, dyaw = pm.x_dof, pm.y_dof, pm.yaw_dof
    mj_fullM(m_addr, d_addr, mass.ctypes.data)
    for i in range(nv):  # τ = M q̈ + c − f_passive (loops: no allocation on the common path)
        total = bias[i] - passive[i]
        for j in range(nv):
            total += mass[i, j] * qacc[j]
        force[i] = total
    limit = pm.arm_torque_max
    fixed = sat  # scratch: which arm dofs (by actuator) are held at the limit
    for k in range(n):
        fixed[lay.arm_act[k]] = abs(force[lay.arm_dof[k]]) > limit
    if fixed.any():
        _resolve_saturated(lay, mass, bias - passive, qacc, force, fixed, limit)
    ctrl[pm.act_x] = force[dx]
    ctrl[pm.act_y] = force[dy]
    ctrl[pm.act_yaw] = force[dyaw]
    for k in range(n):
        ctrl[lay.arm_act[k]] = clip(force[lay.arm_dof[k]], limit)


@njit(cache=True)
def _resolve_saturated(lay, mass, smooth, qacc, force, sat, limit):
    """Hold the saturated arm torques at the limit and re-solve the others (grow the set)."""
    n = lay.n
    nv = qacc.shape[0]
    fixed = np.zeros(nv, dtype=np.bool_)
    for _ in range(n):
        grew = False
        for k in range(n):
            i = lay.arm_dof[k]
            if not fixed[i] and abs(force[i]) > limit:
                fixed[i] = True
                sat[lay.arm_act[k]] = True
                force[i] = clip(force[i], limit)
                grew = True
        if not grew:
            break
        s_idx = np.nonzero(fixed)[0]
        f_idx = np.nonzero(~fixed)[0]
        rhs = force[s_idx] - smooth[s_idx] - mass[s_idx][:, f_idx] @ qacc[f_idx]
        qacc[s_idx] = np.linalg.solve(mass[s_idx][:, s_idx], rhs)
        force[f_idx] = mass[f_idx] @ qacc + smooth[f_idx]


@njit(cache=True)
def _record(pm, ps, prec, i):
    """Nothing beyond the common arrays."""


register_kernels(IdealModel, heading=_heading, control_start=_control_start, reference=_reference,
                 actuate=_actuate, record=_record)  # fmt: skip


# ---------------------------------------------------------------- kernels of the car model
@njit(cache=True)
def _car_heading(pm, views, prev):
    return views.qpos[pm.base.yaw_qpos]


@njit(cache=True)
def _car_actuate(pm, ps, m_addr, d_addr, lay, views, state, u, sat):
    """The car's inverse dynamics: v0' = v0 + h u1, yaw rate after the step ω0' = v0' tan φ / ℓ0
    (the car model's φ), the arm at u3..u_{n+2} (the car's u = (u1, u3..))."""
    base, n = pm.base, lay.n
    h = base.h
    v_next = state[n + 3] + h * u[0]
    w_next = v_next * math.tan(state[-2]) / pm.wheelbase
    yaw_acc = (w_next - views.qvel[base.yaw_dof]) / h
    _platform_qacc(base, ps, views, state[2], v_next, w_next, yaw_acc)
    for k in range(n):
        ps.qacc[lay.arm_dof[k]] = u[1 + k]
    _apply_forces(base, ps, m_addr, d_addr, lay, views, sat)


register_kernels(IdealCarModel, heading=_car_heading, control_start=_control_start, reference=_reference,
                 actuate=_car_actuate, record=_record)  # fmt: skip
