"""The MuJoCo closed loop: one numba function steps physics, reads the state, evaluates the
Theorem 1 controller, actuates through the platform and records samples.

At every control step the loop reads the paper's state x = (x, y, θ0..θn, v0, ω0..ωn) from
mjData between ``mj_step1`` and ``mj_step2`` (end-effector from the site ``ee``, heading from the
platform, θk and ωk from the hinges, v0 as the forward speed of the rear axle, ω0 as the yaw
rate), evaluates the controller and turns its accelerations into actuator commands through the
platform's kernel (:mod:`mm_mujoco.platforms`). The commanded u is the mean acceleration of the
controller's own velocity dynamics ν̇ = u(q, ν) over the control period at the measured
configuration (:func:`_velocity_flow`: one evaluation per step except in the stiff start, where
sub-steps keep every speed inside its bound).

The kernel calls ``mj_step1``/``mj_step2`` of the very libmujoco the Python bindings loaded
(:mod:`mm_mujoco.mjlib`) and records the samples every ``sim.output_dt`` into preallocated
arrays, so a physics step costs no Python at all. It returns to Python at a requested step, or
earlier with a code (:data:`CONTACT`, :data:`WARNING`, :data:`NONFINITE`, :data:`CHECK`: a
state the outcome rules must look at).

Kernel data, all named: :class:`Layout` (model addresses), :class:`Constants`, and the changing
state :class:`LoopState` (a :data:`STATUS` record, the held u, the active target, buffers); the
platform adds its own model, state and recording tuples. The active target (``target``,
``status.target_radius``) is read at every control evaluation, so a caller may move it between
calls; :meth:`ClosedLoop.step_control` applies an external u for one control period.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import mujoco
import numpy as np
from numba import njit

from . import mjlib, names
from .controller import _control_kernel
from .errors import ConfigError
from .outcomes import STALL_PRECHECK_MARGIN
from .platforms import Platform, get_platform
from .platforms.base import actuate, control_start, copy_rows, heading, record, reference
from .potentials import _avoidance_kernel, family_minima_kernel_args
from .scenario import DELTA_AT, NU_MAX_AT, Scenario

mjlib.load()

# return codes of the kernel
SAMPLE, CONTACT, WARNING, NONFINITE, CHECK = range(5)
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


def _views(data: mujoco.MjData) -> Views:
    return Views(
        data.sensordata, data.qpos, data.qvel, data.site_xpos, data.xmat, data.ctrl,
        data.actuator_force, data.warning.number, data.qfrc_bias, data.qfrc_passive,
    )  # fmt: skip


class Layout(NamedTuple):
    """Addresses every platform's model has, looked up by name (:mod:`mm_mujoco.names`)."""

    n: int  # links
    every: int  # physics steps per controller evaluation (mujoco.control_every)
    ee: int  # site id of the end-effector
    vel: int  # sensordata address of the rear-axle velocimeter (forward, lateral, vertical)
    angvel: int  # sensordata address of the chassis angular velocity
    contact: int  # sensordata address of the robot–environment contact count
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
    u: np.ndarray  # (n+2,) u applied (held between controller evaluations)
    target: np.ndarray  # (2,) active target centre: the controller's params.target
    state: np.ndarray  # (2n+5,) paper state measured at this step
    sat: np.ndarray  # (nu,) actuator saturated at this step
    sat_counts: np.ndarray  # (nu,) steps each actuator was saturated
    start: np.ndarray  # (2n+5,) scratch: the controller's start state
    scratch: np.ndarray  # (2n+5,) scratch of _velocity_flow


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

    @classmethod
    def allocate(cls, model: mujoco.MjModel, n: int, capacity: int) -> Recording:
        c = capacity
        return cls(
            np.empty(c), np.empty((c, 2 * n + 5)), np.empty((c, model.nq)), np.empty((c, model.nv)),
            np.empty((c, model.nu)), np.empty((c, n + 2)), np.empty(c, dtype=np.int32), np.empty(c),
            np.empty((c, model.nu), dtype=np.bool_),
        )  # fmt: skip


# ---------------------------------------------------------------- kernels
@njit(cache=True)
def _read_state(lay, pm, views, st, state):
    """Paper state from mjData (after mj_step1 or mj_forward); θ0 unwrapped against st.theta0."""
    n = lay.n
    state[0] = views.site_xpos[lay.ee, 0]
    state[1] = views.site_xpos[lay.ee, 1]
    yaw = heading(pm, views, st.theta0)
    st.theta0 = yaw
    state[2] = yaw
    for k in range(n):
        state[3 + k] = views.qpos[lay.arm_qpos[k]]
        state[n + 4 + 1 + k] = views.qvel[lay.arm_dof[k]]
    state[n + 3] = views.sensordata[lay.vel]
    state[n + 4] = views.sensordata[lay.angvel + 2]


@njit(cache=True)
def _read_state_now(lay, pm, views, ls):
    _read_state(lay, pm, views, ls.status[0], ls.state)


@njit(cache=True)
def _actuate_now(m_addr, d_addr, lay, views, ls, pm, ps, u):
    """Actuate u through the platform without the controller or its reference update."""
    actuate(pm, ps, m_addr, d_addr, lay, views, ls.state, u, ls.sat)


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
def _warned(warning):
    total = 0
    for i in range(warning.shape[0]):
        total += warning[i]
    return total > 0


@njit(cache=True)
def _control_step(m_addr, d_addr, k, lay, consts, views, ls, pm, ps, params, avoid_args):
    """Read the state, evaluate the controller (every ``lay.every`` steps), actuate, count."""
    n = lay.n
    st = ls.status[0]
    state, u, sat = ls.state, ls.u, ls.sat
    _read_state(lay, pm, views, st, state)
    for i in range(state.shape[0]):
        if not math.isfinite(state[i]):
            return NONFINITE
    sat[:] = False
    if k % lay.every == 0 and not st.external:  # u over the control period, from the measurement
        start = ls.start
        start[:] = state
        control_start(pm, ps, start)
        u_mean, evals, stall = _velocity_flow(start, ls.scratch, consts.h * lay.every, params)
        st.g_max = stall
        u[:] = u_mean
        st.evals += evals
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
    if views.sensordata[lay.contact] > 0:
        return CONTACT
    if _any_avoidance_violated(state, avoid_args) or (
        _slow(lay, consts, state) and _may_end(consts, ls, state)
    ):
        return CHECK
    return SAMPLE


@njit(cache=True)
def _slow(lay, consts, state):
    n = lay.n
    for r in range(n + 2):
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
    inside = math.hypot(state[0] - ls.target[0], state[1] - ls.target[1]) <= st.target_radius
    return inside or st.g_max < STALL_PRECHECK_MARGIN * consts.stall_tol


@njit(cache=True)
def _record(rec, prec, i, k, consts, lay, views, ls, pm, ps):
    """Write sample i (step k) into the recording buffers (see :class:`Recording`)."""
    rec.t[i] = k * consts.h
    rec.state[i] = ls.state
    rec.qpos[i] = views.qpos
    rec.qvel[i] = views.qvel
    rec.ctrl[i] = views.ctrl
    rec.u_applied[i] = ls.u
    rec.contacts[i] = views.sensordata[lay.contact]
    rec.lateral_slip[i] = views.sensordata[lay.vel + 1]
    rec.saturated[i] = ls.sat
    record(pm, ps, prec, i)


@njit(cache=True)
def _record_sample(rec, prec, k, consts, lay, views, ls, pm, ps):
    st = ls.status[0]
    _record(rec, prec, st.samples, k, consts, lay, views, ls, pm, ps)
    st.last = k
    st.samples += 1


@njit(cache=True)
def _advance(m_addr, d_addr, k, k_return, pending, lay, consts, views, ls, pm, ps, params,
             avoid_args, rec, prec):  # fmt: skip
    """Step the closed loop from step k, recording samples; return (k, code), mjData after mj_step1.

    ``pending``: finish the step left after mj_step1 first (mj_step2, then k is the next step).
    Samples fall every ``status.per_sample`` steps (``next_sample``, ``samples`` updated in
    place; the step of the last recorded one is ``status.last``). Returns at ``k_return`` with
    SAMPLE, or earlier with CONTACT, WARNING, NONFINITE or CHECK (a state the outcome rules must
    look at).
    """
    warning = views.warning
    st = ls.status[0]
    if pending:
        mjlib.mj_step2(m_addr, d_addr)
        if _warned(warning):
            return k - 1, WARNING
    while True:
        mjlib.mj_step1(m_addr, d_addr)
        if _warned(warning):
            return k, WARNING
        code = _control_step(m_addr, d_addr, k, lay, consts, views, ls, pm, ps, params, avoid_args)
        if k == st.next_sample and code != NONFINITE and st.samples < rec.t.shape[0]:
            _record_sample(rec, prec, k, consts, lay, views, ls, pm, ps)
            st.next_sample += st.per_sample
        if code != SAMPLE or k >= k_return:
            return k, code
        mjlib.mj_step2(m_addr, d_addr)
        if _warned(warning):
            return k, WARNING
        k += 1


# ---------------------------------------------------------------- setup
def load_physics(scenario: Scenario, platform: str | None = None) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compiled model and data at the scenario's initial state (keyframe ``initial``, mj_forward)."""
    from .mjcf import compile_model

    model = compile_model(scenario, resolve_platform(scenario, platform).name)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(names.INITIAL).id)
    mujoco.mj_forward(model, data)
    return model, data


def resolve_platform(scenario: Scenario, platform: str | None) -> Platform:
    """The platform object: ``platform`` if given, else the scenario's ``mujoco.platform``."""
    return get_platform(scenario.mujoco.platform if platform is None else platform)


def steps_per_sample(scenario: Scenario) -> int:
    ratio = scenario.sim.output_dt / scenario.mujoco.timestep
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"sim.output_dt: {scenario.sim.output_dt:g} must be a whole multiple of "
            f"mujoco.timestep = {scenario.mujoco.timestep:g} for the MuJoCo backend"
        )
    return steps


def _layout(model: mujoco.MjModel, scenario: Scenario) -> Layout:
    n = scenario.n
    joints = [model.joint(names.joint(k)) for k in range(1, n + 1)]
    return Layout(
        n, int(scenario.mujoco.control_every), model.site(names.EE).id,
        int(model.sensor_adr[model.sensor(names.REAR_AXLE_VEL).id]),
        int(model.sensor_adr[model.sensor(names.CHASSIS_ANGVEL).id]),
        int(model.sensor_adr[model.sensor(names.ROBOT_CONTACTS).id]),
        np.array([j.qposadr[0] for j in joints], dtype=np.int64),
        np.array([j.dofadr[0] for j in joints], dtype=np.int64),
        np.array([model.actuator(names.arm_actuator(k)).id for k in range(1, n + 1)], dtype=np.int64),
    )  # fmt: skip


def _loop_state(model: mujoco.MjModel, scenario: Scenario) -> LoopState:
    x0 = scenario.initial_state
    status = np.zeros(1, STATUS)
    status["theta0"] = x0[2]
    status["target_radius"] = scenario.target_radius
    status["last"] = -1
    status["per_sample"] = steps_per_sample(scenario)
    return LoopState(
        status, np.zeros(scenario.n + 2), np.array(scenario.target_center, dtype=float),
        np.empty(x0.size), np.zeros(model.nu, dtype=np.bool_), np.zeros(model.nu, dtype=np.int64),
        np.empty(x0.size), np.empty(x0.size),
    )  # fmt: skip


class ClosedLoop:
    """A model, its data and the bound kernel state, stepped sample by sample.

    :func:`mm_mujoco.mujoco_backend.simulate` is the entry point; this object is for tests,
    benchmarks and callers that step the loop themselves (:meth:`advance`, :meth:`step_control`).
    """

    def __init__(self, scenario: Scenario, platform: str | None = None, capacity: int | None = None) -> None:
        self.scenario = scenario
        self.platform = resolve_platform(scenario, platform)
        self.model, self.data = load_physics(scenario, self.platform.name)
        m, d = self.model, self.data
        self.addresses = (m._address, d._address)
        self.layout = _layout(m, scenario)
        self.consts = Constants(float(scenario.mujoco.timestep), float(scenario.sim.speed_tol),
                                float(scenario.sim.stall_tol))  # fmt: skip
        self.views = _views(d)
        self.ls = _loop_state(m, scenario)
        self.pmodel = self.platform.kernel_model(m, d, scenario)
        self.pstate = self.platform.kernel_state(m, scenario)
        # the controller reads the active target from the loop state (a caller may move it)
        self.params = tuple(scenario.params._replace(target=self.ls.target))
        self.avoid_args = family_minima_kernel_args(scenario.params)
        self.k = 0
        self.pending = False
        if capacity is None:
            k_max = round(scenario.sim.t_max / scenario.mujoco.timestep)
            capacity = k_max // int(self.status["per_sample"]) + 2
        self.recording = Recording.allocate(m, scenario.n, capacity)
        self.precording = self.platform.allocate_recording(capacity)

    # ---------------------------------------------------------------- views of the state
    @property
    def status(self) -> np.void:
        """The STATUS record (counters, maxima, sampling), a view."""
        return self.ls.status[0]

    @property
    def state(self) -> np.ndarray:
        """The paper state read at the current step (the kernel's buffer)."""
        return self.ls.state

    @property
    def u(self) -> np.ndarray:
        """u applied at the current step (the kernel's buffer)."""
        return self.ls.u

    @property
    def sat(self) -> np.ndarray:
        """Per actuator: saturated at the current step (the kernel's buffer)."""
        return self.ls.sat

    @property
    def target(self) -> np.ndarray:
        """The active target centre the controller steers to (write to move it)."""
        return self.ls.target

    @property
    def samples(self) -> int:
        """Samples recorded so far."""
        return int(self.status["samples"])

    @property
    def steps(self) -> int:
        """Physics steps taken."""
        return int(self.status["steps"])

    # ---------------------------------------------------------------- stepping
    def advance(self, k_return: int) -> int:
        """Run to step ``k_return`` (or an earlier event), recording the samples on the way.

        mjData is left after mj_step1 of step ``self.k``; returns the kernel's code.
        """
        self.k, code = _advance(
            *self.addresses, self.k + self.pending, k_return, self.pending, self.layout,
            self.consts, self.views, self.ls, self.pmodel, self.pstate, self.params,
            self.avoid_args, self.recording, self.precording,
        )  # fmt: skip
        self.pending = code != WARNING
        return code

    def step_control(self, u: np.ndarray) -> int:
        """Apply the accelerations u (n+2,) for one control period in place of the controller.

        Runs ``mujoco.control_every`` physics steps through the platform's reference model and
        actuation (recording samples as :meth:`advance` does) and completes the last one, so
        that ``self.state`` is the state at the end of the period, not yet actuated. Returns
        the kernel's code: SAMPLE, or the event that stopped the period early (mjData then as
        :meth:`advance` leaves it). :meth:`advance` hands control back to the controller.
        """
        self.ls.u[:] = np.asarray(u, dtype=float)
        self.status["external"] = True
        try:
            last = self.k + self.pending + self.layout.every - 1
            code = self.advance(last)
        finally:
            self.status["external"] = False
        if code != SAMPLE:
            return code
        mujoco.mj_step2(self.model, self.data)  # what the kernel's next call would do first
        self.k, self.pending = last + 1, False
        if self.data.warning.number.any():
            return WARNING
        mujoco.mj_step1(self.model, self.data)  # positions and sensors only: repeated harmlessly
        self.read_state()
        return SAMPLE

    def record_now(self) -> int:
        """Record the current instant as a sample (unless it is already the last); its index."""
        st = self.status
        if st["last"] != self.k and self.samples < self.recording.t.size:
            _record_sample(self.recording, self.precording, self.k, self.consts, self.layout,
                           self.views, self.ls, self.pmodel, self.pstate)  # fmt: skip
        return self.samples - 1

    def reset_to_initial(self) -> None:
        """mjData back to the keyframe ``initial``, the state buffer to the initial state."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(names.INITIAL).id)
        mujoco.mj_forward(self.model, self.data)
        self.ls.state[:] = self.scenario.initial_state

    def read_state(self) -> np.ndarray:
        """The paper state of mjData as it is now (after mj_step1 or mj_forward)."""
        _read_state_now(self.layout, self.pmodel, self.views, self.ls)
        return self.ls.state.copy()

    def step_with(self, u: np.ndarray, nu_ref: tuple[float, float] | None = None) -> np.ndarray:
        """One physics step applying prescribed accelerations u (n+2,) through the actuation.

        ``nu_ref`` = (v_ref, ω_ref) replaces the platform reference model's speeds (``wheeled``;
        there u1 is the drive feed-forward). Bypasses the controller and the reference update
        (tests and calibration); returns the state read before the step.
        """
        mujoco.mj_step1(self.model, self.data)
        state = self.read_state()
        u = np.ascontiguousarray(u, dtype=float)
        self.ls.sat[:] = False
        if nu_ref is not None:
            self.platform.set_reference(self.pstate, nu_ref)
        _actuate_now(*self.addresses, self.layout, self.views, self.ls, self.pmodel, self.pstate, u)
        mujoco.mj_step2(self.model, self.data)
        return state

    # ---------------------------------------------------------------- read-outs
    @property
    def lateral_slip(self) -> float:
        """Sideways velocity of the rear axle in the chassis frame [m/s]."""
        return float(self.data.sensordata[self.layout.vel + 1])

    def robot_contacts(self) -> int:
        return int(self.data.sensordata[self.layout.contact])

    def contact_names(self) -> list[str]:
        """'robot geom – environment geom' for each robot contact now in mjData."""
        m, d = self.model, self.data
        env = m.body(names.ENVIRONMENT).id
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
        names_ = list(mujoco.mjtWarning.__members__)[: mujoco.mjtWarning.mjNWARNING]
        return [f"{names_[i]} ×{c}" for i, c in enumerate(self.data.warning.number) if c]

    def arrays(self) -> dict[str, np.ndarray]:
        """The extra arrays of a Run: the common recording (minus t, state) and the platform's."""
        count = self.samples
        common = {name: getattr(self.recording, name)[:count].copy()
                  for name in Recording._fields[2:]}  # fmt: skip
        return common | copy_rows(self.precording, count)

    def summary_counts(self) -> dict[str, Any]:
        """Counters and maxima of the run so far (the summary's loop part)."""
        st, steps = self.status, max(self.steps, 1)
        names_ = [self.model.actuator(a).name for a in range(self.model.nu)]
        return {
            "controller_evaluations_per_step": st["evals"] / steps,
            "saturation_fraction": st["any_sat"] / steps,
            "saturation_by_actuator": {name: self.ls.sat_counts[a] / steps for a, name in enumerate(names_)},
            "max_lateral_slip": float(st["max_slip"]),
            "max_slip_ratio": float(st["max_ratio"]),
        }
