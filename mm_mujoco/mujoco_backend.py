"""The MuJoCo backend: the Theorem 1 controller closing the loop on simulated physics.

At every control step the backend reads the paper's state x = (x, y, θ0..θn, v0, ω0..ωn) from
mjData between ``mj_step1`` and ``mj_step2`` (end-effector from the site ``ee``, heading from the
chassis, θk and ωk from the hinges, v0 as the forward speed of the rear axle, ω0 as the yaw rate),
evaluates the controller and turns its accelerations into actuator commands. The commanded u is
the mean acceleration of the controller's own velocity dynamics ν̇ = u(q, ν) over the step at
the measured configuration (:func:`_velocity_flow`: one evaluation per step except in the stiff
start, where sub-steps keep every speed inside its bound).

* ``ideal``: inverse dynamics. The desired accelerations are u for yaw and arm and, for the rear
  axle (x, y), the acceleration that brings its velocity to (v0 + h u1) e(θ0 + h ω0') after the step
  (ω0' = ω0 + h u2): the no-sideslip constraint held exactly per step. The forces are
  τ = M q̈_des + c(q, q̇) − f_passive from the mass matrix and bias forces ``mj_step1`` computed (what
  ``mj_inverse`` returns for this contact-free model, without a second collision pass); arm
  torques beyond their limit are clipped and the remaining joints re-solved around them.
* ``wheeled``: a reference model for the speeds, ν̇_ref = −(δ∘ν_ref + G)/g with G, g evaluated at
  the measured configuration but at the reference speeds ν_ref (a stable filter towards −G/δ;
  feeding back the measured speeds instead closes a deadbeat loop, δh = 1, through the lagging
  car and servos), ω_ref clamped to the tightest turn the car can make at that speed (steering
  lock |v_ref| tan φ_max/ℓ0, tyre grip a_lat/|v_ref|); Ackermann steering for the curvature
  ω_ref/v_ref (held while |v_ref| is below a speed floor, rate limited), rear-wheel torques =
  feed-forward m u1 r/2 plus speed feedback, clipped at the torque limit and near the friction
  limit; the arm by implicit joint velocity servos tracking ω_ref,k += h u_k (kept within
  τ_max/kv of the measured ω_k).

Outcomes as in the ODE backend (:func:`mm_mujoco.ode.classify`), plus ``collision`` on any
physical robot–obstacle or robot–wall contact and ``diverged`` on a MuJoCo warning or a
non-finite state; each is recorded with its time, never raised.

The loop runs inside one numba function that calls ``mj_step1``/``mj_step2`` of the very
libmujoco the Python bindings loaded (by symbol, on the bindings' model and data pointers) and
records the samples every ``sim.output_dt`` into preallocated arrays, so a physics step costs no
Python at all. Python takes over only for a possible outcome (``classify``), a callback
(``on_sample`` at every sample, ``progress`` every 50 samples) or the end.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import llvmlite.binding as llvm
import mujoco
import numpy as np
from numba import njit, types

from . import mjcf
from .controller import _control_kernel
from .errors import ConfigError
from .ode import classify, sample_signals
from .potentials import _avoidance_kernel, family_minima_kernel_args, state_minima
from .results import Run
from .rundir import write_atomic
from .scenario import DELTA_AT, NU_MAX_AT, Scenario

STEER_SPEED_FLOOR = 0.05  # [m/s] below |v_ref| the steering holds its last curvature
FRICTION_MARGIN = 0.9  # rear-wheel torque clipped at this fraction of μ N r
LATERAL_GRIP = 0.5  # the reference turns at most at this fraction of μ g sideways
PROGRESS_EVERY = 50  # samples between progress() calls


def _libmujoco_path() -> str:
    """The libmujoco shared library the bindings link to (loading it again returns that one)."""
    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(folder.glob(pattern))
        if found:
            return str(found[-1])
    raise ImportError(f"libmujoco not found beside the mujoco bindings in {folder}")


# Symbols resolved by name at link time (so the kernels can be cached); pointers as integers.
llvm.load_library_permanently(_libmujoco_path())
_mj_step1 = types.ExternalFunction("mj_step1", types.void(types.uint64, types.uint64))
_mj_step2 = types.ExternalFunction("mj_step2", types.void(types.uint64, types.uint64))
_mj_fullM = types.ExternalFunction("mj_fullM", types.void(*[types.uint64] * 3))

# ---------------------------------------------------------------- kernel layouts
# ints: model addresses (fixed header, then per-link blocks of n)
(I_WHEELED, I_N, I_EVERY, I_EE, I_CHASSIS, I_VEL, I_ANGVEL, I_CONTACT, I_YAW_Q, I_YAW_D,
 I_X_D, I_Y_D, I_ACT_X, I_ACT_Y, I_ACT_YAW, I_DRIVE_L, I_DRIVE_R, I_STEER_L, I_STEER_R,
 I_ARM) = range(20)  # fmt: skip
# reals: constants
(R_H, R_L0, R_B0, R_KMAX, R_VFLOOR, R_STEER_RATE, R_MEFF, R_WR, R_TLIM, R_TAU, R_SPEED_TOL,
 R_ARM_TMAX, R_ARM_KV, R_ALAT, R_TX, R_TY, R_TR, R_STALL, R_SIZE) = range(19)  # fmt: skip
# mem: persistent loop state (M_GMAX: max |G_r/δ_r| at the last evaluation), then u held
# between control evaluations (n+2), then the arm joints' velocity references (n)
(M_THETA0, M_VREF, M_WREF, M_STEER, M_KAPPA, M_MAXSLIP, M_MAXRATIO, M_GMAX, M_U) = range(9)
# counters
C_STEPS, C_ANYSAT, C_TURNLIM, C_EVALS, C_LAST, C_SIZE = range(6)
# return codes of the kernel
SAMPLE, CONTACT, WARNING, NONFINITE, CHECK = range(5)
_SLIP_MIN_SPEED = 0.1  # [m/s] below this speed the slip ratio is not tracked


class _Views(NamedTuple):
    """mjData arrays bound once (views on the C memory) for the kernel."""

    sensordata: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    site_xpos: np.ndarray
    xmat: np.ndarray
    ctrl: np.ndarray
    actuator_force: np.ndarray
    warning: np.ndarray
    qfrc_bias: np.ndarray
    qfrc_passive: np.ndarray


def _views(data: mujoco.MjData) -> _Views:
    return _Views(
        data.sensordata, data.qpos, data.qvel, data.site_xpos, data.xmat, data.ctrl,
        data.actuator_force, data.warning.number, data.qfrc_bias, data.qfrc_passive,
    )  # fmt: skip


# ---------------------------------------------------------------- state read-out
@njit(cache=True)
def _read_state(ints, views, mem, state):
    """Paper state from mjData (after mj_step1 or mj_forward); θ0 unwrapped against mem."""
    sensordata, qpos, qvel, site_xpos, xmat = views[0], views[1], views[2], views[3], views[4]
    n = ints[I_N]
    ee = ints[I_EE]
    state[0] = site_xpos[ee, 0]
    state[1] = site_xpos[ee, 1]
    if ints[I_WHEELED]:
        b = ints[I_CHASSIS]
        yaw = math.atan2(xmat[b, 3], xmat[b, 0])
        prev = mem[M_THETA0]
        yaw += 2.0 * math.pi * round((prev - yaw) / (2.0 * math.pi))
    else:
        yaw = qpos[ints[I_YAW_Q]]
    mem[M_THETA0] = yaw
    state[2] = yaw
    for k in range(n):
        state[3 + k] = qpos[ints[I_ARM + k]]
        state[n + 4 + 1 + k] = qvel[ints[I_ARM + n + k]]
    state[n + 3] = sensordata[ints[I_VEL]]
    state[n + 4] = sensordata[ints[I_ANGVEL] + 2]


@njit(cache=True)
def _any_avoidance_violated(state, avoid_args):
    walls, eo, ro, sing, ubound = _avoidance_kernel(state, *avoid_args)
    return (
        _nonpositive(walls) or _nonpositive(eo) or _nonpositive(ro) or _nonpositive(sing)
        or _nonpositive(ubound)
    )  # fmt: skip


@njit(cache=True)
def _nonpositive(values):
    for v in values.flat:
        if v <= 0.0:
            return True
    return False


# ---------------------------------------------------------------- actuation
@njit(cache=True)
def _clip(value, limit):
    return min(limit, max(-limit, value))


@njit(cache=True)
def _actuate_ideal(m_addr, d_addr, ints, reals, views, state, u, qacc, force, mass, sat):
    """Inverse dynamics τ = M q̈_des + c − f_passive for the no-sideslip platform and the arm.

    Arm torques beyond the limit are fixed at it and the other accelerations kept: the forces on
    the free joints F then follow from M_FF a_F + M_FS a_S = τ_F − c_F with the saturated joints'
    accelerations a_S = M_SS⁻¹ (τ_S − c_S − M_SF a_F) (so the platform keeps rolling without slip).
    """
    qvel, ctrl, bias, passive = views[2], views[5], views[8], views[9]
    n = ints[I_N]
    h = reals[R_H]
    nv = qacc.shape[0]
    qacc[:] = 0.0
    v_next = state[n + 3] + h * u[0]
    w_next = state[n + 4] + h * u[1]
    heading = state[2] + h * w_next
    dx, dy, dyaw = ints[I_X_D], ints[I_Y_D], ints[I_YAW_D]
    qacc[dx] = (v_next * math.cos(heading) - qvel[dx]) / h
    qacc[dy] = (v_next * math.sin(heading) - qvel[dy]) / h
    qacc[dyaw] = u[1]
    for k in range(n):
        qacc[ints[I_ARM + n + k]] = u[2 + k]
    _mj_fullM(m_addr, d_addr, mass.ctypes.data)
    for i in range(nv):  # τ = M q̈ + c − f_passive (loops: no allocation on the common path)
        total = bias[i] - passive[i]
        for j in range(nv):
            total += mass[i, j] * qacc[j]
        force[i] = total
    limit = reals[R_ARM_TMAX]
    fixed = sat  # scratch: which arm dofs (by actuator) are held at the limit
    for k in range(n):
        fixed[ints[I_ARM + 2 * n + k]] = abs(force[ints[I_ARM + n + k]]) > limit
    if fixed.any():
        _resolve_saturated(ints, mass, bias - passive, qacc, force, fixed, limit)
    ctrl[ints[I_ACT_X]] = force[dx]
    ctrl[ints[I_ACT_Y]] = force[dy]
    ctrl[ints[I_ACT_YAW]] = force[dyaw]
    for k in range(n):
        ctrl[ints[I_ARM + 2 * n + k]] = _clip(force[ints[I_ARM + n + k]], limit)


@njit(cache=True)
def _resolve_saturated(ints, mass, smooth, qacc, force, sat, limit):
    """Hold the saturated arm torques at the limit and re-solve the others (grow the set)."""
    n = ints[I_N]
    nv = qacc.shape[0]
    fixed = np.zeros(nv, dtype=np.bool_)
    for _ in range(n):
        grew = False
        for k in range(n):
            i = ints[I_ARM + n + k]
            if not fixed[i] and abs(force[i]) > limit:
                fixed[i] = True
                sat[ints[I_ARM + 2 * n + k]] = True
                force[i] = _clip(force[i], limit)
                grew = True
        if not grew:
            break
        s_idx = np.nonzero(fixed)[0]
        f_idx = np.nonzero(~fixed)[0]
        rhs = force[s_idx] - smooth[s_idx] - mass[s_idx][:, f_idx] @ qacc[f_idx]
        qacc[s_idx] = np.linalg.solve(mass[s_idx][:, s_idx], rhs)
        force[f_idx] = mass[f_idx] @ qacc + smooth[f_idx]


@njit(cache=True)
def _velocity_flow(start, scratch, horizon, params):
    """Mean acceleration over ``horizon`` of ν̇ = u(q, ν) (Theorem 1) at the frozen measured q.

    The controller's velocity dynamics are as stiff as the physics step (δ h = 1 for δ = 500):
    one Euler step of the large accelerations at the start can throw a speed past its bound
    ν_max. Explicit sub-steps never move a speed more than half its margin to the bound it heads
    for, so no U barrier is crossed within a step; once u is moderate a step is one evaluation.
    Returns (u_mean (n+2,), number of controller evaluations, max |G_r/δ_r| at ``start``).
    """
    nu_max, delta = params[NU_MAX_AT], params[DELTA_AT]
    n_nu = nu_max.shape[0]
    n3 = start.shape[0] - n_nu
    scratch[:] = start
    remaining = horizon
    floor = horizon / 64.0
    evals = 0
    stall = 0.0
    while remaining > 1e-12 * horizon:
        u, big_g = _control_kernel(scratch, *params)[:2]
        if evals == 0:
            stall = np.max(np.abs(big_g / delta))
        evals += 1
        tau = remaining
        for r in range(n_nu):
            nu = scratch[n3 + r]
            if u[r] != 0.0:
                toward = u[r] * nu >= 0.0
                margin = nu_max[r] - abs(nu) if toward else nu_max[r] + abs(nu)
                tau = min(tau, 0.5 * max(margin, 0.0) / abs(u[r]))
        tau = min(remaining, max(tau, floor))
        for r in range(n_nu):
            scratch[n3 + r] += tau * u[r]
        remaining -= tau
    return (scratch[n3:] - start[n3:]) / horizon, evals, stall


@njit(cache=True)
def _platform_reference(reals, mem, u):
    """ν_ref += h (u1, u2), ω_ref within the tightest turn at that speed; was it clamped?

    The turn is limited by the steering lock, |ω_ref| ≤ |v_ref| κ_max, and by tyre grip,
    |ω_ref| ≤ a_lat/|v_ref| (lateral acceleration v ω).
    """
    h = reals[R_H]
    v_ref = mem[M_VREF] + h * u[0]
    w_ref = mem[M_WREF] + h * u[1]
    speed = abs(v_ref)
    limit = speed * reals[R_KMAX]
    if speed * limit > reals[R_ALAT]:
        limit = reals[R_ALAT] / speed
    mem[M_VREF] = v_ref
    mem[M_WREF] = _clip(w_ref, limit)
    return abs(w_ref) > limit


@njit(cache=True)
def _actuate_wheeled(ints, reals, views, state, u, mem, sat):
    """Ackermann steering towards κ = ω_ref/v_ref, rear-wheel torques for v_ref, arm servos."""
    ctrl, act_force = views[5], views[6]
    n = ints[I_N]
    h = reals[R_H]
    v_ref, w_ref = mem[M_VREF], mem[M_WREF]
    # steering: hold the curvature while v_ref is near zero (no lock-to-lock flips), rate limit
    if abs(v_ref) >= reals[R_VFLOOR]:
        mem[M_KAPPA] = w_ref / v_ref
    wheelbase = reals[R_L0]
    target = math.atan(wheelbase * mem[M_KAPPA])
    step = reals[R_STEER_RATE] * h
    change = target - mem[M_STEER]
    mem[M_STEER] += _clip(change, step)
    left, right = mjcf.ackermann(math.tan(mem[M_STEER]) / wheelbase, wheelbase, reals[R_B0])
    sl, sr = ints[I_STEER_L], ints[I_STEER_R]
    ctrl[sl] = left
    ctrl[sr] = right
    rate_limited = abs(change) > step
    sat[sl] = rate_limited
    sat[sr] = rate_limited
    # rear wheels: feed-forward m_eff u1 plus feedback on the rear-axle speed, shared equally
    force = reals[R_MEFF] * (u[0] + (v_ref - state[n + 3]) / reals[R_TAU])
    torque = 0.5 * force * reals[R_WR]
    limit = reals[R_TLIM]
    for a in (ints[I_DRIVE_L], ints[I_DRIVE_R]):
        sat[a] = abs(torque) > limit
        ctrl[a] = _clip(torque, limit)
    # arm: implicit velocity servos on the reference ω_ref += h u (a steady disturbance torque
    # costs a velocity offset τ/kv, not an acceleration error), ω_ref kept within the force
    # limit's reach of the measured ω (no wind-up); saturation seen in the last step's force
    limit = reals[R_ARM_TMAX]
    reach = limit / reals[R_ARM_KV]
    for k in range(n):
        a = ints[I_ARM + 2 * n + k]
        measured = state[n + 5 + k]
        ref = mem[M_U + n + 2 + k] + h * u[2 + k]
        ref = min(measured + reach, max(measured - reach, ref))
        mem[M_U + n + 2 + k] = ref
        ctrl[a] = ref
        sat[a] = abs(act_force[a]) >= limit * (1.0 - 1e-9)


@njit(cache=True)
def _warned(warning):
    total = 0
    for i in range(warning.shape[0]):
        total += warning[i]
    return total > 0


@njit(cache=True)
def _control_step(m_addr, d_addr, k, ints, reals, views, mem, counters, sat_counts, state, u,
                  sat, work, params, avoid_args):  # fmt: skip
    """Read the state, evaluate the controller (every I_EVERY steps), write ctrl, count."""
    n = ints[I_N]
    qacc, force, mass = work[1], work[2], work[4]
    _read_state(ints, views, mem, state)
    for i in range(state.shape[0]):
        if not math.isfinite(state[i]):
            return NONFINITE
    evaluate = k % ints[I_EVERY] == 0
    sat[:] = False
    start, scratch = work[0], work[3]
    if evaluate:  # u over the control period, from the measured state (wheeled: ν_ref platform)
        start[:] = state
        if ints[I_WHEELED]:  # the speeds of the reference model, the measured configuration
            start[n + 3] = mem[M_VREF]
            start[n + 4] = mem[M_WREF]
            start[n + 5 :] = mem[M_U + n + 2 : M_U + 2 * n + 2]
        u_mean, evals, stall = _velocity_flow(start, scratch, reals[R_H] * ints[I_EVERY], params)
        mem[M_GMAX] = stall
        mem[M_U : M_U + n + 2] = u_mean
        counters[C_EVALS] += evals
    u[:] = mem[M_U : M_U + n + 2]
    if ints[I_WHEELED]:
        counters[C_TURNLIM] += _platform_reference(reals, mem, u)
        _actuate_wheeled(ints, reals, views, state, u, mem, sat)
    else:
        _actuate_ideal(m_addr, d_addr, ints, reals, views, state, u, qacc, force, mass, sat)
    slip = abs(views[0][ints[I_VEL] + 1])
    mem[M_MAXSLIP] = max(mem[M_MAXSLIP], slip)
    speed = abs(state[n + 3])
    if speed >= _SLIP_MIN_SPEED:
        mem[M_MAXRATIO] = max(mem[M_MAXRATIO], slip / speed)
    any_sat = False
    for a in range(sat.shape[0]):
        if sat[a]:
            sat_counts[a] += 1
            any_sat = True
    counters[C_ANYSAT] += any_sat
    counters[C_STEPS] += 1
    if views[0][ints[I_CONTACT]] > 0:
        return CONTACT
    if _any_avoidance_violated(state, avoid_args) or (
        _slow(ints, reals, state) and _may_end(reals, state, mem)
    ):
        return CHECK
    return SAMPLE


@njit(cache=True)
def _slow(ints, reals, state):
    n = ints[I_N]
    for r in range(n + 2):
        if abs(state[n + 3 + r]) >= reals[R_SPEED_TOL]:
            return False
    return True


@njit(cache=True)
def _may_end(reals, state, mem):
    """A slow state classify could end: inside the target, or G/δ near its stall tolerance.

    (A prefilter with a 100× margin on G, evaluated at the controller's start state; the
    decision is :func:`mm_mujoco.ode.classify`'s.)
    """
    inside = math.hypot(state[0] - reals[R_TX], state[1] - reals[R_TY]) <= reals[R_TR]
    return inside or mem[M_GMAX] < 100.0 * reals[R_STALL]


@njit(cache=True)
def _record(rec, i, k, h, ints, views, mem, state, u, sat):
    """Write sample i (step k) into the recording buffers (see :class:`_Recording`)."""
    sensordata, qpos, qvel, ctrl = views[0], views[1], views[2], views[5]
    rec.t[i] = k * h
    rec.state[i] = state
    rec.qpos[i] = qpos
    rec.qvel[i] = qvel
    rec.ctrl[i] = ctrl
    rec.u_applied[i] = u
    rec.contacts[i] = sensordata[ints[I_CONTACT]]
    rec.lateral_slip[i] = sensordata[ints[I_VEL] + 1]
    rec.saturated[i] = sat
    rec.nu_ref[i, 0] = mem[M_VREF]
    rec.nu_ref[i, 1] = mem[M_WREF]
    rec.steer[i] = mem[M_STEER]


@njit(cache=True)
def _advance(m_addr, d_addr, k, k_return, pending, sampling, ints, reals, views, mem, counters,
             sat_counts, state, u, sat, work, params, avoid_args, rec):  # fmt: skip
    """Step the closed loop from step k, recording samples; return (k, code), mjData after mj_step1.

    ``pending``: finish the step left after mj_step1 first (mj_step2, then k is the next step).
    ``sampling`` = (steps per sample, next sample step, next sample index), updated in place;
    the step of the last recorded sample is ``counters[C_LAST]``. Returns at ``k_return`` with
    SAMPLE, or earlier with CONTACT, WARNING, NONFINITE or CHECK (a state ``classify`` must
    look at).
    """
    warning = views[7]
    if pending:
        _mj_step2(m_addr, d_addr)
        if _warned(warning):
            return k - 1, WARNING
    while True:
        _mj_step1(m_addr, d_addr)
        if _warned(warning):
            return k, WARNING
        code = _control_step(m_addr, d_addr, k, ints, reals, views, mem, counters, sat_counts,
                             state, u, sat, work, params, avoid_args)  # fmt: skip
        if k == sampling[1] and code != NONFINITE and sampling[2] < rec.t.shape[0]:
            _record(rec, sampling[2], k, reals[R_H], ints, views, mem, state, u, sat)
            counters[C_LAST] = k
            sampling[1] += sampling[0]
            sampling[2] += 1
        if code != SAMPLE or k >= k_return:
            return k, code
        _mj_step2(m_addr, d_addr)
        if _warned(warning):
            return k, WARNING
        k += 1


# ---------------------------------------------------------------- setup
def _platform(scenario: Scenario, platform: str | None) -> str:
    return mjcf.check_platform(scenario.mujoco.platform if platform is None else platform)


def load_physics(scenario: Scenario, platform: str | None = None) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compiled model and data at the scenario's initial state (keyframe ``initial``, mj_forward)."""
    model = mjcf.compile_model(scenario, _platform(scenario, platform))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("initial").id)
    mujoco.mj_forward(model, data)
    return model, data


def write_model_xml(scenario: Scenario, path: str | Path, platform: str | None = None) -> None:
    """Write one self-contained MJCF file that loads with ``mujoco.MjModel.from_xml_path``
    (compiled first: a model MuJoCo refuses is a ConfigError and nothing is written)."""
    xml = mjcf.model_xml(scenario, _platform(scenario, platform))
    mjcf.compile_xml(xml)
    write_atomic(path, xml)


def _layout(model: mujoco.MjModel, scenario: Scenario, wheeled: bool) -> np.ndarray:
    """Addresses the kernel reads and writes, looked up by name."""
    n = scenario.n
    ints = np.full(I_ARM + 3 * n, -1, dtype=np.int64)
    ints[I_WHEELED] = wheeled
    ints[I_N] = n
    ints[I_EVERY] = scenario.mujoco.control_every
    ints[I_EE] = model.site("ee").id
    ints[I_CHASSIS] = model.body("chassis").id
    ints[I_VEL] = model.sensor_adr[model.sensor("rear_axle_vel").id]
    ints[I_ANGVEL] = model.sensor_adr[model.sensor("chassis_angvel").id]
    ints[I_CONTACT] = model.sensor_adr[model.sensor("robot_contacts").id]
    if wheeled:
        for slot, name in ((I_DRIVE_L, "drive_left"), (I_DRIVE_R, "drive_right"),
                           (I_STEER_L, "steer_left"), (I_STEER_R, "steer_right")):  # fmt: skip
            ints[slot] = model.actuator(name).id
    else:
        ints[I_YAW_Q] = model.joint("platform_yaw").qposadr[0]
        ints[I_YAW_D] = model.joint("platform_yaw").dofadr[0]
        ints[I_X_D] = model.joint("platform_x").dofadr[0]
        ints[I_Y_D] = model.joint("platform_y").dofadr[0]
        for slot, name in ((I_ACT_X, "force_x"), (I_ACT_Y, "force_y"), (I_ACT_YAW, "torque_yaw")):
            ints[slot] = model.actuator(name).id
    for k in range(n):
        joint = model.joint(f"joint{k + 1}")
        ints[I_ARM + k] = joint.qposadr[0]
        ints[I_ARM + n + k] = joint.dofadr[0]
        ints[I_ARM + 2 * n + k] = model.actuator(f"arm{k + 1}").id
    return ints


def _rear_wheel_torque_limit(model: mujoco.MjModel, data: mujoco.MjData, scenario: Scenario) -> float:
    """min(torque limit, margin × μ × static rear-wheel load × r) [N m] per rear wheel."""
    s = scenario.mujoco
    chassis = model.body("chassis").id
    mass = model.body_subtreemass[chassis]
    rear = data.site("rear_axle").xpos[:2]
    heading = data.xmat[chassis].reshape(3, 3)[:2, 0]
    com_ahead = float((data.subtree_com[chassis][:2] - rear) @ heading)
    gravity = -model.opt.gravity[2]
    rear_load = mass * gravity * (1.0 - com_ahead / scenario.platform_length) / 2
    return float(min(s.wheel_torque_max, FRICTION_MARGIN * s.friction * rear_load * s.wheel_radius))


def _effective_mass(model: mujoco.MjModel) -> float:
    """Robot mass plus the wheels' rolling inertia I/r² [kg] (for the drive feed-forward)."""
    mass = float(model.body_subtreemass[model.body("chassis").id])
    for name in mjcf.WHEEL_NAMES:
        body = model.body(f"wheel_{name}")
        joint = model.joint(f"spin_{name}")
        spin_inertia = body.inertia[1] + model.dof_armature[joint.dofadr[0]]
        mass += float(spin_inertia) / model.geom(f"wheel_{name}").size[0] ** 2
    return mass


def _reals(model, data, scenario: Scenario, wheeled: bool) -> np.ndarray:
    s = scenario.mujoco
    reals = np.zeros(R_SIZE)
    reals[R_H] = s.timestep
    reals[R_L0] = scenario.platform_length
    reals[R_B0] = scenario.platform_width
    reals[R_KMAX] = mjcf.max_curvature(scenario)
    reals[R_VFLOOR] = STEER_SPEED_FLOOR
    reals[R_STEER_RATE] = s.steer_rate
    reals[R_WR] = s.wheel_radius
    reals[R_TAU] = s.drive_time_constant
    reals[R_SPEED_TOL] = scenario.sim.speed_tol
    reals[R_ARM_TMAX] = s.arm_torque_max
    reals[R_ARM_KV] = s.arm_kv
    reals[R_TX], reals[R_TY] = scenario.target_center
    reals[R_TR] = scenario.target_radius
    reals[R_STALL] = scenario.sim.stall_tol
    if wheeled:
        reals[R_MEFF] = _effective_mass(model)
        reals[R_TLIM] = _rear_wheel_torque_limit(model, data, scenario)
        reals[R_ALAT] = LATERAL_GRIP * s.friction * -model.opt.gravity[2]
    return reals


def _initial_memory(scenario: Scenario) -> np.ndarray:
    n = scenario.n
    x0 = scenario.initial_state
    mem = np.zeros(M_U + 2 * n + 2)
    mem[M_THETA0] = x0[2]
    mem[M_U + n + 2 :] = x0[n + 5 :]
    kappa = mjcf.initial_curvature(scenario)
    mem[M_VREF] = x0[n + 3]
    mem[M_WREF] = np.clip(x0[n + 4], -abs(x0[n + 3]) * mjcf.max_curvature(scenario),
                          abs(x0[n + 3]) * mjcf.max_curvature(scenario))  # fmt: skip
    mem[M_KAPPA] = kappa
    mem[M_STEER] = math.atan(scenario.platform_length * kappa)
    return mem


def _steps_per_sample(scenario: Scenario) -> int:
    ratio = scenario.sim.output_dt / scenario.mujoco.timestep
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"sim.output_dt: {scenario.sim.output_dt:g} must be a whole multiple of "
            f"mujoco.timestep = {scenario.mujoco.timestep:g} for the MuJoCo backend"
        )
    return steps


class ClosedLoop:
    """A model, its data and the bound kernel state, stepped sample by sample.

    Exposed for tests and benchmarks; :func:`simulate` is the entry point.
    """

    def __init__(self, scenario: Scenario, platform: str | None = None, capacity: int | None = None) -> None:
        self.scenario = scenario
        self.platform = _platform(scenario, platform)
        self.wheeled = self.platform == "wheeled"
        self.model, self.data = load_physics(scenario, self.platform)
        m, d = self.model, self.data
        self.addresses = (m._address, d._address)
        self.ints = _layout(m, scenario, self.wheeled)
        self.reals = _reals(m, d, scenario, self.wheeled)
        self.views = _views(d)
        self.mem = _initial_memory(scenario)
        self.counters = np.zeros(C_SIZE, dtype=np.int64)
        self.sat_counts = np.zeros(m.nu, dtype=np.int64)
        self.state = np.empty(2 * scenario.n + 5)
        self.u = np.zeros(scenario.n + 2)
        self.sat = np.zeros(m.nu, dtype=np.bool_)
        self.work = (np.empty_like(self.state), np.zeros(m.nv), np.zeros(m.nv),
                     np.empty_like(self.state), np.zeros((m.nv, m.nv)))  # fmt: skip
        self.params = tuple(scenario.params)
        self.avoid_args = family_minima_kernel_args(scenario.params)
        self.k = 0
        self.pending = False
        self.counters[C_LAST] = -1
        self.sampling = np.array([_steps_per_sample(scenario), 0, 0], dtype=np.int64)
        self.recording = _Recording.allocate(self, capacity)

    @property
    def samples(self) -> int:
        """Samples recorded so far."""
        return int(self.sampling[2])

    def advance(self, k_return: int) -> int:
        """Run to step ``k_return`` (or an earlier event), recording the samples on the way.

        mjData is left after mj_step1 of step ``self.k``; returns the kernel's code.
        """
        self.k, code = _advance(
            *self.addresses, self.k + self.pending, k_return, self.pending, self.sampling,
            self.ints, self.reals, self.views, self.mem, self.counters, self.sat_counts,
            self.state, self.u, self.sat, self.work, self.params, self.avoid_args, self.recording,
        )  # fmt: skip
        self.pending = code != WARNING
        return code

    def record_now(self) -> int:
        """Record the current instant as a sample (unless it is already the last); its index."""
        if self.counters[C_LAST] != self.k and self.samples < self.recording.t.size:
            i = int(self.sampling[2])
            _record(self.recording, i, self.k, self.reals[R_H], self.ints, self.views, self.mem,
                    self.state, self.u, self.sat)  # fmt: skip
            self.counters[C_LAST] = self.k
            self.sampling[2] += 1
        return int(self.sampling[2]) - 1

    def reset_to_initial(self) -> None:
        """mjData back to the keyframe ``initial``, the state buffer to the initial state."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key("initial").id)
        mujoco.mj_forward(self.model, self.data)
        self.state[:] = self.scenario.initial_state

    def read_state(self) -> np.ndarray:
        """The paper state of mjData as it is now (after mj_step1 or mj_forward)."""
        _read_state(self.ints, self.views, self.mem, self.state)
        return self.state.copy()

    def step_with(self, u: np.ndarray, nu_ref: tuple[float, float] | None = None) -> np.ndarray:
        """One physics step applying prescribed accelerations u (n+2,) through the actuation.

        ``wheeled``: ``nu_ref`` = (v_ref, ω_ref) replaces the reference model's speeds and u1 is
        the drive feed-forward. Bypasses the controller (tests and calibration); returns the
        state read before the step.
        """
        mujoco.mj_step1(self.model, self.data)
        state = self.read_state()
        u = np.ascontiguousarray(u, dtype=float)
        self.sat[:] = False
        if self.wheeled:
            if nu_ref is not None:
                self.mem[M_VREF], self.mem[M_WREF] = nu_ref
            _actuate_wheeled(self.ints, self.reals, self.views, self.state, u, self.mem, self.sat)
        else:
            _actuate_ideal(*self.addresses, self.ints, self.reals, self.views, self.state, u,
                           self.work[1], self.work[2], self.work[4], self.sat)  # fmt: skip
        mujoco.mj_step2(self.model, self.data)
        return state

    @property
    def lateral_slip(self) -> float:
        """Sideways velocity of the rear axle in the chassis frame [m/s]."""
        return float(self.data.sensordata[self.ints[I_VEL] + 1])

    def robot_contacts(self) -> int:
        return int(self.data.sensordata[self.ints[I_CONTACT]])

    def contact_names(self) -> list[str]:
        """'robot geom – environment geom' for each robot contact now in mjData."""
        m, d = self.model, self.data
        env = m.body("environment").id
        out = []
        for i in range(d.ncon):
            g1, g2 = d.contact.geom[i]
            if env in (m.geom_bodyid[g1], m.geom_bodyid[g2]):
                robot, other = (g1, g2) if m.geom_bodyid[g2] == env else (g2, g1)
                pair = f"{m.geom(robot).name} – {m.geom(other).name}"
                if pair not in out:
                    out.append(pair)
        return out

    def warnings(self) -> list[str]:
        names = list(mujoco.mjtWarning.__members__)[: mujoco.mjtWarning.mjNWARNING]
        return [f"{names[i]} ×{c}" for i, c in enumerate(self.data.warning.number) if c]


class _Recording(NamedTuple):
    """Preallocated sample arrays, filled in place by the kernel (one row per sample)."""

    t: np.ndarray
    state: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    u_applied: np.ndarray
    contacts: np.ndarray
    lateral_slip: np.ndarray
    saturated: np.ndarray
    nu_ref: np.ndarray
    steer: np.ndarray

    @classmethod
    def allocate(cls, loop: ClosedLoop, capacity: int | None) -> _Recording:
        """Room for every sample up to t_max plus the final instant."""
        m, sc = loop.model, loop.scenario
        if capacity is None:
            k_max = round(sc.sim.t_max / sc.mujoco.timestep)
            capacity = k_max // int(loop.sampling[0]) + 2
        return cls(
            np.empty(capacity), np.empty((capacity, loop.state.size)), np.empty((capacity, m.nq)),
            np.empty((capacity, m.nv)), np.empty((capacity, m.nu)),
            np.empty((capacity, loop.u.size)), np.empty(capacity, dtype=np.int32),
            np.empty(capacity), np.empty((capacity, m.nu), dtype=np.bool_),
            np.empty((capacity, 2)), np.empty(capacity),
        )  # fmt: skip

    def arrays(self, count: int, wheeled: bool) -> dict[str, np.ndarray]:
        """The extra arrays of a Run (copies of the first ``count`` rows)."""
        names = ["qpos", "qvel", "ctrl", "u_applied", "contacts", "lateral_slip", "saturated"]
        if wheeled:
            names += ["nu_ref", "steer"]
        return {name: getattr(self, name)[:count].copy() for name in names}


def simulate(
    scenario: Scenario,
    platform: str | None = None,
    *,
    progress: Callable[[float], None] | None = None,
    on_sample: Callable[[int, float, mujoco.MjModel, mujoco.MjData], None] | None = None,
) -> Run:
    """Run the closed loop in MuJoCo from the scenario's initial state until an outcome.

    Args:
        scenario: the resolved scenario (``scenario.mujoco`` holds the physical settings).
        platform: ``wheeled`` or ``ideal``; None takes ``scenario.mujoco.platform``.
        progress: called with the simulated time [s] now and then.
        on_sample: ``on_sample(i, t, model, data)`` after sample i is recorded, with mjData at
            that instant (``mj_forward`` on the recorded ``qpos`` reproduces the scene).

    Returns:
        A Run with backend ``mujoco``: samples every ``sim.output_dt`` of simulated time (plus
        the final instant), the state read from mjData, u/L/L̇/minima at those states, and the
        extra arrays ``qpos``, ``qvel``, ``ctrl``, ``u_applied`` (the accelerations commanded),
        ``contacts`` (robot–environment contacts), ``lateral_slip``
        (rear axle, [m/s]), ``saturated`` (per actuator: at its torque limit, or a steering
        servo rate-limited), and for ``wheeled`` ``nu_ref`` (v_ref, ω_ref) and ``steer`` (the
        bicycle steering angle [rad]). The summary adds ``platform``, ``physics_steps``,
        ``real_time_factor`` (simulated over loop wall time, callbacks excluded),
        ``saturation_fraction`` (steps with any actuator saturated), ``saturation_by_actuator``,
        ``max_lateral_slip`` [m/s], ``max_slip_ratio`` (slip/speed above 0.1 m/s),
        ``max_contacts``, ``controller_evaluations_per_step`` and for ``wheeled``
        ``turn_limited_fraction`` (steps with ω_ref clamped to the car's tightest turn).
    """
    start_wall = time.perf_counter()
    loop = ClosedLoop(scenario, platform)
    h = scenario.mujoco.timestep
    k_max = round(scenario.sim.t_max / h)
    sps = int(loop.sampling[0])
    # return to Python at every sample only for a callback; progress every PROGRESS_EVERY samples
    stride = sps if on_sample is not None else sps * PROGRESS_EVERY
    outcome, message = None, ""
    callback_wall, loop_start, next_return, reported = 0.0, None, 0, 0
    while outcome is None:
        code = loop.advance(min(next_return, k_max))
        if loop_start is None:  # exclude the kernel's first-call compilation
            loop_start = time.perf_counter()
        k = loop.k
        t = k * h
        if code == WARNING:  # MuJoCo has reset mjData: the last recorded sample stays the last
            outcome = "diverged"
            message = f"MuJoCo warning at t = {(k + 1) * h:.4g} s: {', '.join(loop.warnings())}"
            if loop.samples == 0:
                loop.reset_to_initial()
                loop.record_now()
            break
        if code == CONTACT:
            outcome = "collision"
            message = f"contact {', '.join(loop.contact_names())} at t = {t:.3f} s"
        elif code == NONFINITE:
            outcome, message = "diverged", f"non-finite state at t = {t:.4g} s"
        elif code == CHECK or k >= k_max:  # the kernel flags every state classify could end
            outcome = classify(scenario, loop.state, state_minima(loop.avoid_args, loop.state))
            if outcome is None and k >= k_max:
                outcome = "timeout"
        if outcome is not None:
            loop.record_now()
        if k >= next_return:
            next_return += stride
        mark = time.perf_counter()
        if on_sample is not None:
            for i in range(reported, loop.samples):
                on_sample(i, float(loop.recording.t[i]), loop.model, loop.data)
            reported = loop.samples
        if progress is not None and (outcome is not None or k % (sps * PROGRESS_EVERY) == 0):
            progress(t)
        callback_wall += time.perf_counter() - mark
    loop_wall = time.perf_counter() - (loop_start or start_wall) - callback_wall
    return _finish(scenario, loop, outcome, message, loop_wall, start_wall)


def _finish(scenario, loop, outcome, message, loop_wall, start_wall) -> Run:
    count = loop.samples
    rec = loop.recording
    states = rec.state[:count].copy()
    u, lyap, ldot, minima = sample_signals(scenario.params, states)
    if not message:
        from .ode import describe_outcome

        message = describe_outcome(outcome, scenario, states[-1], minima[-1], rec.t[count - 1])
    steps = int(loop.counters[C_STEPS])
    h = scenario.mujoco.timestep
    names = [loop.model.actuator(a).name for a in range(loop.model.nu)]
    summary: dict[str, Any] = {
        "platform": loop.platform,
        "timestep": h,
        "control_every": scenario.mujoco.control_every,
        "physics_steps": steps,
        "controller_evaluations_per_step": loop.counters[C_EVALS] / max(steps, 1),
        "real_time_factor": steps * h / loop_wall if loop_wall > 0 else None,
        "saturation_fraction": loop.counters[C_ANYSAT] / max(steps, 1),
        "saturation_by_actuator": {name: loop.sat_counts[a] / max(steps, 1) for a, name in enumerate(names)},
        "max_lateral_slip": float(loop.mem[M_MAXSLIP]),
        "max_slip_ratio": float(loop.mem[M_MAXRATIO]),
        "max_contacts": int(rec.contacts[:count].max()),
    }
    if loop.wheeled:
        summary["turn_limited_fraction"] = loop.counters[C_TURNLIM] / max(steps, 1)
    return Run(
        scenario=scenario, backend="mujoco", outcome=outcome, t=rec.t[:count].copy(),
        state=states, u=u, L=lyap, Ldot=ldot, minima=minima,
        wall_time_s=time.perf_counter() - start_wall, message=message,
        extra_arrays=rec.arrays(count, loop.wheeled), extra_summary=summary,
    )  # fmt: skip
