"""The compiled MuJoCo closed loop: one numba function steps physics, reads the state, evaluates
the Theorem 1 controller, actuates through the platform and records samples.

At every control step the kernel reads the robot model's state from mjData between ``mj_step1``
and ``mj_step2`` (the paper's x = (x, y, θ0..θn, v0, ω0..ωn): end-effector from the site ``ee``,
heading from the platform, θk and ωk from the hinges, v0 as the forward speed of the rear axle,
ω0 as the yaw rate; the car's has no ω0 and carries its φ and σ, integrated here over each
physics step), evaluates the model's controller and turns its accelerations into actuator
commands through the platform's kernel (:mod:`mm_mujoco.sim.platforms`). What differs by model is
in its loop hooks (:mod:`mm_mujoco.robot_models.loop`), chosen by the type of its loop tuple. The commanded u is the mean acceleration of the
controller's own velocity dynamics ν̇ = u(q, ν) over the control period at the measured
configuration (:func:`_velocity_flow`: one evaluation per step except in the stiff start, where
sub-steps keep every speed inside its bound).

It calls ``mj_step1``/``mj_step2`` of the very libmujoco the Python bindings loaded
(:mod:`mm_mujoco.sim.mjlib`) and records the samples every ``sim.output_dt`` into preallocated
arrays, so a physics step costs no Python at all. It returns to Python at a requested step, or
earlier with a code (:data:`CONTACT`, :data:`WARNING`, :data:`NONFINITE`, :data:`CHECK`: a
state the outcome rules must look at; :data:`HANDOVER`: the end-effector came within
``status.handover_radius`` of the active target, for a caller that switches targets).

Kernel data, all named: :class:`Layout` (model addresses), :class:`Constants`, and the changing
state :class:`LoopState` (a :data:`STATUS` record, the held u, the active target, buffers); the
platform adds its own model, state and recording tuples, the robot model its loop tuple. The active target (``target``,
``status.target_radius``) is read at every control evaluation. Python-side set-up and stepping:
:mod:`mm_mujoco.sim.loop`.
"""  # noqa: E501

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit

from mm_mujoco.outcomes import STALL_PRECHECK_MARGIN
from mm_mujoco.robot_models.loop import advance as advance_model
from mm_mujoco.robot_models.loop import avoidance, bounds, control, gain, read_speeds, remember
from mm_mujoco.sim import mjlib
from mm_mujoco.sim.moving import cancelling, place, read_obstacles
from mm_mujoco.sim.platforms.base import actuate, control_start, heading, record, reference

mjlib.load()


# return codes of the kernel
SAMPLE, CONTACT, WARNING, NONFINITE, CHECK, HANDOVER = range(6)
_SLIP_MIN_SPEED = 0.1  # [m/s] below this speed the slip ratio is not tracked


class Views(NamedTuple):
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
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray


def views(data: mujoco.MjData) -> Views:
    return Views(
        data.sensordata,
        data.qpos,
        data.qvel,
        data.site_xpos,
        data.xmat,
        data.ctrl,
        data.actuator_force,
        data.warning.number,
        data.qfrc_bias,
        data.qfrc_passive,
        data.mocap_pos,
        data.mocap_quat,
    )


class Layout(NamedTuple):
    """Addresses every platform's model has, looked up by name (:mod:`mm_mujoco.sim.names`)."""

    n: int  # links
    every: int  # physics steps per controller evaluation (mujoco.control_every)
    ee: int  # site id of the end-effector
    vel: int  # sensordata address of the rear-axle velocimeter (forward, lateral, vertical)
    angvel: int  # sensordata address of the chassis angular velocity
    contact: int  # sensordata address of the robot–environment contact count
    contacts: int  # contact sensors from there on (1 + one per moving obstacle, consecutive)
    arm_qpos: np.ndarray  # (n,) qpos address of joint k
    arm_dof: np.ndarray  # (n,) dof address of joint k
    arm_act: np.ndarray  # (n,) actuator id of joint k


class Constants(NamedTuple):
    h: float  # [s] physics step
    speed_tol: float  # sim.speed_tol: every speed below it counts as slow
    stall_tol: float  # sim.stall_tol


STATUS = np.dtype(
    [
        ("theta0", np.float64),  # the last heading read (unwrapping reference)
        ("g_max", np.float64),  # max |G_r/δ_r| at the last controller evaluation
        ("max_slip", np.float64),  # [m/s] largest lateral slip so far
        ("max_ratio", np.float64),  # largest slip / speed above _SLIP_MIN_SPEED
        ("target_radius", np.float64),  # [m] of the active target
        ("handover_radius", np.float64),  # [m] HANDOVER within this of the target (0: never)
        ("steps", np.int64),  # physics steps taken
        ("any_sat", np.int64),  # steps with some actuator saturated
        ("evals", np.int64),  # controller evaluations
        ("last", np.int64),  # step of the last recorded sample (−1: none)
        ("per_sample", np.int64),  # physics steps per sample
        ("next_sample", np.int64),  # step of the next sample
        ("samples", np.int64),  # samples recorded
        ("external", np.bool_),  # u comes from step_control, not from the controller
    ],
    align=True,
)


class LoopState(NamedTuple):
    """What changes from step to step (arrays, written in place by the kernel)."""

    status: np.ndarray  # (1,) STATUS
    u: np.ndarray  # (|ν|,) u applied (held between controller evaluations)
    target: np.ndarray  # (2,) active target centre: the controller's params.target
    state: np.ndarray  # (dim,) the model's state at this step: measured, and its own extra states
    sat: np.ndarray  # (nu,) actuator saturated at this step
    sat_counts: np.ndarray  # (nu,) steps each actuator was saturated
    start: np.ndarray  # (dim,) scratch: the controller's start state
    scratch: np.ndarray  # (dim,) scratch of _velocity_flow


class Recording(NamedTuple):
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
    mocap_pos: np.ndarray  # the moving obstacles' poses (none: no column)
    mocap_quat: np.ndarray

    @classmethod
    def allocate(cls, model: mujoco.MjModel, dim: int, n_nu: int, capacity: int) -> Recording:
        """Rows for ``capacity`` samples of a model state of ``dim`` entries with |ν| = ``n_nu``."""
        c = capacity
        return cls(
            np.empty(c),
            np.empty((c, dim)),
            np.empty((c, model.nq)),
            np.empty((c, model.nv)),
            np.empty((c, model.nu)),
            np.empty((c, n_nu)),
            np.empty(c, dtype=np.int32),
            np.empty(c),
            np.empty((c, model.nu), dtype=np.bool_),
            np.empty((c, model.nmocap, 3)),
            np.empty((c, model.nmocap, 4)),
        )


# ---------------------------------------------------------------- kernels
@njit(cache=True)
def _read_state(lay, pm, mk, views, st, state):
    """The model's measured state from mjData (after mj_step1 or mj_forward): q here, ν by the
    model's hook; θ0 unwrapped against st.theta0. The model's own extra states stay."""
    n = lay.n
    state[0] = views.site_xpos[lay.ee, 0]
    state[1] = views.site_xpos[lay.ee, 1]
    yaw = heading(pm, views, st.theta0)
    st.theta0 = yaw
    state[2] = yaw
    for k in range(n):
        state[3 + k] = views.qpos[lay.arm_qpos[k]]
    read_speeds(mk, lay, views, state)


@njit(cache=True)
def _read_state_now(lay, pm, mk, views, ls):
    _read_state(lay, pm, mk, views, ls.status[0], ls.state)


@njit(cache=True)
def _actuate_now(m_addr, d_addr, lay, views, ls, pm, ps, u):
    """Actuate u through the platform without the controller or its reference update."""
    actuate(pm, ps, m_addr, d_addr, lay, views, ls.state, u, ls.sat)


@njit(cache=True)
def _any_avoidance_violated(mk, state, avoid_args):
    walls, eo, ro, sing, ubound = avoidance(mk, state, avoid_args)
    return (
        _nonpositive(walls)
        or _nonpositive(eo)
        or _nonpositive(ro)
        or _nonpositive(sing)
        or _nonpositive(ubound)
    )


@njit(cache=True)
def _nonpositive(values):
    for v in values.flat:
        if v <= 0.0:
            return True
    return False


@njit(cache=True)
def _velocity_flow(mk, n3, start, scratch, horizon, params, mv=None, target=None):
    """Mean acceleration over ``horizon`` of ν̇ = u(q, ν) (Theorem 1) at the frozen measured q.

    The controller's velocity dynamics are as stiff as the physics step (δ h = 1 for δ = 500):
    one Euler step of the large accelerations at the start can throw a speed past its bound
    ν_max. Explicit sub-steps never move a speed more than half its margin to the bound it heads
    for, so no U barrier is crossed within a step; once u is moderate a step is one evaluation.
    ν sits after the n3 entries of q; the model's extra states (after ν) stay frozen over the
    period. Returns (u_mean (|ν|,), number of controller evaluations, max |G_r/δ_r| at ``start``);
    the model remembers what its extra states need from the evaluation at ``start``.
    With ``mv`` (:class:`mm_mujoco.sim.moving.Movers`) and ``obstacles.compensation: cancel``, u
    carries the cancelling term of the moving obstacles (their known velocities; ``target`` the
    active target), :func:`mm_mujoco.robot_models.moving.cancel_term`.
    """
    nu_max, delta = bounds(mk, params)
    n_nu = nu_max.shape[0]
    scratch[:] = start
    remaining = horizon
    floor = horizon / 64.0
    evals = 0
    stall = 0.0
    while remaining > 1e-12 * horizon:
        u, big_g, g_v, g_w = control(mk, scratch, params)
        if mv is not None:  # (numba drops the branch where mv is not given)
            if mv.cancel:
                u = u + cancelling(mv, scratch, gain(mk, scratch, params), target, n3, n_nu)
        if evals == 0:
            stall = np.max(np.abs(big_g / delta))
            remember(mk, scratch, params, g_v, g_w)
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
    return (scratch[n3 : n3 + n_nu] - start[n3 : n3 + n_nu]) / horizon, evals, stall


@njit(cache=True)
def _warned(warning):
    total = 0
    for i in range(warning.shape[0]):
        total += warning[i]
    return total > 0


@njit(cache=True)
def _control_step(m_addr, d_addr, k, lay, consts, views, ls, pm, ps, mk, params, avoid_args, mv):
    """Read the state (and the moving obstacles' poses), step the model's extra states, evaluate
    the controller (every ``lay.every`` steps), actuate, count."""
    n = lay.n
    st = ls.status[0]
    state, u, sat = ls.state, ls.u, ls.sat
    _read_state(lay, pm, mk, views, st, state)
    read_obstacles(mv, views.mocap_pos, views.mocap_quat)
    if st.evals > 0:  # the extra states (φ, σ) move over the step just taken, by the held G
        advance_model(mk, state, consts.h)
    for i in range(state.shape[0]):
        if not math.isfinite(state[i]):
            return NONFINITE
    sat[:] = False
    if k % lay.every == 0:  # a control period starts, from the measurement
        start = ls.start
        start[:] = state
        control_start(pm, ps, start)
        if not st.external:  # u over the period
            u_mean, evals, stall = _velocity_flow(
                mk, n + 3, start, ls.scratch, consts.h * lay.every, params, mv, ls.target
            )
            st.g_max = stall
            u[:] = u_mean
            st.evals += evals
        else:  # u given (the environment): the model's extra states (φ, σ) still follow G at the start
            g_v, g_w = control(mk, start, params)[2:]
            remember(mk, start, params, g_v, g_w)
            st.evals += 1
    reference(pm, ps, u)
    actuate(pm, ps, m_addr, d_addr, lay, views, state, u, sat)
    slip = abs(views.sensordata[lay.vel + 1])
    st.max_slip = max(st.max_slip, slip)
    speed = abs(state[n + 3])
    if speed >= _SLIP_MIN_SPEED:
        st.max_ratio = max(st.max_ratio, slip / speed)
    any_sat = False
    for a in range(sat.shape[0]):
        if sat[a]:
            ls.sat_counts[a] += 1
            any_sat = True
    st.any_sat += any_sat
    st.steps += 1
    if _contacts(lay, views) > 0:
        return CONTACT
    if _any_avoidance_violated(mk, state, avoid_args) or (
        _slow(lay, consts, state, u.shape[0]) and _may_end(consts, ls, state)
    ):
        return CHECK
    if st.handover_radius > 0.0 and _to_target(ls, state) < st.handover_radius:
        return HANDOVER
    return SAMPLE


@njit(cache=True)
def _contacts(lay, views):
    """The robot's contacts with walls, fixed and moving obstacles (the contact sensors)."""
    total = 0.0
    for c in range(lay.contacts):
        total += views.sensordata[lay.contact + c]
    return total


@njit(cache=True)
def _slow(lay, consts, state, n_nu):
    n = lay.n
    for r in range(n_nu):
        if abs(state[n + 3 + r]) >= consts.speed_tol:
            return False
    return True


@njit(cache=True)
def _may_end(consts, ls, state):
    """A slow state the outcome rules could end: inside the target, or G/δ near stall.

    (A prefilter with a :data:`~mm_mujoco.outcomes.STALL_PRECHECK_MARGIN` margin on G, evaluated
    at the controller's start state; the decision is :func:`mm_mujoco.outcomes.classify`'s.)
    """
    st = ls.status[0]
    inside = _to_target(ls, state) <= st.target_radius
    return inside or st.g_max < STALL_PRECHECK_MARGIN * consts.stall_tol


@njit(cache=True)
def _to_target(ls, state):
    """Distance [m] of the end-effector from the active target."""
    return math.hypot(state[0] - ls.target[0], state[1] - ls.target[1])


@njit(cache=True)
def _record(rec, prec, i, k, consts, lay, views, ls, pm, ps):
    """Write sample i (step k) into the recording buffers (see :class:`Recording`)."""
    rec.t[i] = k * consts.h
    rec.state[i] = ls.state
    rec.qpos[i] = views.qpos
    rec.qvel[i] = views.qvel
    rec.ctrl[i] = views.ctrl
    rec.u_applied[i] = ls.u
    rec.contacts[i] = _contacts(lay, views)
    rec.lateral_slip[i] = views.sensordata[lay.vel + 1]
    rec.saturated[i] = ls.sat
    rec.mocap_pos[i] = views.mocap_pos
    rec.mocap_quat[i] = views.mocap_quat
    record(pm, ps, prec, i)


@njit(cache=True)
def _record_sample(rec, prec, k, consts, lay, views, ls, pm, ps):
    st = ls.status[0]
    _record(rec, prec, st.samples, k, consts, lay, views, ls, pm, ps)
    st.last = k
    st.samples += 1


@njit(cache=True)
def _advance(
    m_addr,
    d_addr,
    k,
    k_return,
    pending,
    lay,
    consts,
    views,
    ls,
    pm,
    ps,
    mk,
    params,
    avoid_args,
    mv,
    rec,
    prec,
):
    """Step the closed loop from step k, recording samples; return (k, code), mjData after mj_step1.

    ``pending``: finish the step left after mj_step1 first (mj_step2, then k is the next step).
    Samples fall every ``status.per_sample`` steps (``next_sample``, ``samples`` updated in
    place; the step of the last recorded one is ``status.last``). Returns at ``k_return`` with
    SAMPLE, or earlier with CONTACT, WARNING, NONFINITE, CHECK (a state the outcome rules must
    look at) or HANDOVER. The moving obstacles (``mv``) are placed on their schedule at each
    step's time before its mj_step1.
    """
    warning = views.warning
    st = ls.status[0]
    if pending:
        mjlib.mj_step2(m_addr, d_addr)
        if _warned(warning):
            return k - 1, WARNING
    while True:
        place(mv, k * consts.h, views.mocap_pos, views.mocap_quat)
        mjlib.mj_step1(m_addr, d_addr)
        if _warned(warning):
            return k, WARNING
        code = _control_step(m_addr, d_addr, k, lay, consts, views, ls, pm, ps, mk, params, avoid_args, mv)
        if k == st.next_sample and code != NONFINITE and st.samples < rec.t.shape[0]:
            _record_sample(rec, prec, k, consts, lay, views, ls, pm, ps)
            st.next_sample += st.per_sample
        if code != SAMPLE or k >= k_return:
            return k, code
        mjlib.mj_step2(m_addr, d_addr)
        if _warned(warning):
            return k, WARNING
        k += 1
