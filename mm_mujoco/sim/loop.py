"""The MuJoCo closed loop from Python: set-up by name, stepping, read-outs (:class:`ClosedLoop`).

The compiled loop itself (state read-out, controller, actuation through the platform, recording)
is :mod:`mm_mujoco.sim.kernel`; this module binds a compiled model and data to its named
records. The active target (:attr:`ClosedLoop.target`, ``status["target_radius"]``) is read at
every controller evaluation, so a caller may move it between calls; with
``status["handover_radius"]`` > 0 the loop returns :data:`HANDOVER` once the end-effector is that
close to it (route guidance switches waypoints there). :meth:`ClosedLoop.step_control` applies
an external u for one control period.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from mm_mujoco.lbcs.motion import ObstaclePoses
from mm_mujoco.robot_models import model_of
from mm_mujoco.scenario import Scenario, steps_per_sample
from mm_mujoco.sim import moving, names
from mm_mujoco.sim.kernel import (
    CHECK,
    CONTACT,
    HANDOVER,
    NONFINITE,
    SAMPLE,
    STATUS,
    WARNING,
    Constants,
    Layout,
    LoopState,
    Recording,
    _actuate_now,
    _advance,
    _read_state_now,
    _record_sample,
    views,
)
from mm_mujoco.sim.platforms import Platform, resolve_platform
from mm_mujoco.sim.platforms.base import copy_rows

__all__ = [
    "CHECK",
    "CONTACT",
    "HANDOVER",
    "NONFINITE",
    "SAMPLE",
    "WARNING",
    "ClosedLoop",
    "load_physics",
    "resolve_platform",
]

# Samples the recording holds at first; it doubles whenever a run fills it, up to the samples of a
# run to sim.t_max, so a run that ends early never pays for its t_max (the bundled runs of 600 s
# record 30 000 samples).
INITIAL_SAMPLES = 4096


# ---------------------------------------------------------------- setup
def load_physics(
    scenario: Scenario, platform: Platform | str | None = None
) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compiled model and data at the scenario's initial state (keyframe ``initial``, mj_forward)."""
    from mm_mujoco.sim.mjcf import compile_model

    model = compile_model(scenario, resolve_platform(scenario, platform))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(names.INITIAL).id)
    moving.place_obstacles(model, data, scenario, 0.0)
    mujoco.mj_forward(model, data)
    return model, data


def _layout(model: mujoco.MjModel, scenario: Scenario) -> Layout:
    n = scenario.n
    joints = [model.joint(names.joint(k)) for k in range(1, n + 1)]
    contact = int(model.sensor_adr[model.sensor(names.ROBOT_CONTACTS).id])
    sensors = [names.ROBOT_CONTACTS] + [
        moving.contact_sensor_name(moving.body_name(*b)) for b in moving.moving_bodies(scenario)
    ]
    if [int(model.sensor_adr[model.sensor(s).id]) for s in sensors] != list(
        range(contact, contact + len(sensors))
    ):
        raise RuntimeError("the contact sensors are not consecutive in sensordata")
    return Layout(
        n,
        int(scenario.mujoco.control_every),
        model.site(names.EE).id,
        int(model.sensor_adr[model.sensor(names.REAR_AXLE_VEL).id]),
        int(model.sensor_adr[model.sensor(names.CHASSIS_ANGVEL).id]),
        contact,
        len(sensors),
        np.array([j.qposadr[0] for j in joints], dtype=np.int64),
        np.array([j.dofadr[0] for j in joints], dtype=np.int64),
        np.array([model.actuator(names.arm_actuator(k)).id for k in range(1, n + 1)], dtype=np.int64),
    )


def _loop_state(model: mujoco.MjModel, scenario: Scenario) -> LoopState:
    x0 = scenario.initial_state
    n_nu = len(model_of(scenario).nu_labels(scenario.n))
    status = np.zeros(1, STATUS)
    status["theta0"] = x0[2]
    status["target_radius"] = scenario.target_radius
    status["last"] = -1
    status["per_sample"] = steps_per_sample(scenario.sim, scenario.mujoco)
    # the state starts at x0: the model's extra states (not measured) go on from there
    return LoopState(
        status,
        np.zeros(n_nu),
        np.array(scenario.target_center, dtype=float),
        x0.copy(),
        np.zeros(model.nu, dtype=np.bool_),
        np.zeros(model.nu, dtype=np.int64),
        np.empty(x0.size),
        np.empty(x0.size),
    )


class ClosedLoop:
    """A model, its data and the bound kernel state, stepped sample by sample.

    :func:`mm_mujoco.sim.backend.simulate` is the entry point; this object is for tests,
    benchmarks and callers that step the loop themselves (:meth:`advance`, :meth:`step_control`).
    """

    def __init__(
        self, scenario: Scenario, platform: Platform | str | None = None, capacity: int | None = None
    ) -> None:
        self.scenario = scenario
        self.robot = robot = model_of(scenario)
        self.platform = resolve_platform(scenario, platform)
        self.model, self.data = load_physics(scenario, self.platform)
        m, d = self.model, self.data
        self.addresses = (m._address, d._address)
        self.layout = _layout(m, scenario)
        self.consts = Constants(
            float(scenario.mujoco.timestep), float(scenario.sim.speed_tol), float(scenario.sim.stall_tol)
        )
        self.views = views(d)
        self.ls = _loop_state(m, scenario)
        self.pmodel = self.platform.loop_model(m, d, scenario)
        self.pstate = self.platform.kernel_state(m, scenario)
        # the controller reads the active target from the loop state (a caller may move it) and
        # the obstacles from arrays the kernel writes from the MuJoCo state (moving obstacles)
        self.obstacles = moving.obstacle_arrays(scenario)
        self.params = robot.kernel_args(scenario, self._posable(scenario, target=self.ls.target))
        self.mk = robot.loop_model(self.params)
        self.avoid_args = robot.avoidance_args(robot.kernel_args(scenario, self._posable(scenario)))
        self.movers = moving.movers(m, scenario, self.obstacles)
        self.k = 0
        self.pending = False
        if capacity is None:  # grown as the run records, up to a run to sim.t_max
            k_max = round(scenario.sim.t_max / scenario.mujoco.timestep)
            self.max_samples = k_max // int(self.status["per_sample"]) + 2
            capacity = min(self.max_samples, INITIAL_SAMPLES)
        else:  # fixed: samples past it are not recorded
            self.max_samples = capacity
        self.recording = Recording.allocate(m, self.ls.state.size, self.ls.u.size, capacity)
        self.precording = self.platform.allocate_recording(capacity)

    # ---------------------------------------------------------------- views of the state
    @property
    def status(self) -> np.void:
        """The STATUS record (counters, maxima, sampling), a view."""
        return self.ls.status[0]

    @property
    def state(self) -> np.ndarray:
        """The model's state at the current step (the kernel's buffer)."""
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

    def _posable(self, scenario: Scenario, **fields: np.ndarray):
        """The scenario's ControlParams with the loop's obstacle arrays (and ``fields``). Fixed
        obstacles keep the scenario's read-only arrays: the kernels' signatures stay those the
        start-up compiled (a writable array is another numba type)."""
        obstacles = self.obstacles if scenario.moving else {}
        return scenario.params._replace(**obstacles, **fields)

    def set_leg(self, leg: Scenario) -> None:
        """Steer to a route leg's problem from the next evaluation on: its target and its δ
        (:meth:`mm_mujoco.guidance.legs.Legs.leg_scenario`); the model's loop states go on."""
        self.target[:] = leg.target_center
        self.params = self.robot.kernel_args(leg, self._posable(leg, target=self.ls.target))

    def obstacle_poses(self) -> ObstaclePoses | None:
        """The controller's obstacles as the MuJoCo state has them now (lbcs.motion.ObstaclePoses,
        velocities from the schedule); None without moving obstacles."""
        if not self.scenario.moving:
            return None
        mv = self.movers
        return ObstaclePoses(
            *(a.copy() for a in (mv.ell_center, mv.ell_rotation, mv.ell_velocity, mv.ell_spin)),
            *(a.copy() for a in (mv.rod_start, mv.rod_end, mv.rod_velocity)),
        )

    def posed_args(self, leg: Scenario) -> tuple:
        """The leg's kernel arguments with the obstacles where they are now (copies: the outcome
        rules read them in Python)."""
        arrays = {name: a.copy() for name, a in self.obstacles.items()}
        for a in arrays.values():
            a.setflags(write=False)
        return self.robot.kernel_args(leg, leg.params._replace(**arrays))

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
        while True:  # in spans the recording has rows for; the same steps as one call
            self.k, code = _advance(
                *self.addresses,
                self.k + self.pending,
                self._span_end(k_return),
                self.pending,
                self.layout,
                self.consts,
                self.views,
                self.ls,
                self.pmodel,
                self.pstate,
                self.mk,
                self.params,
                self.avoid_args,
                self.movers,
                self.recording,
                self.precording,
            )
            self.pending = code != WARNING
            if code != SAMPLE or self.k >= k_return:
                return code

    def _span_end(self, k_return: int) -> int:
        """The last step the kernel may run to now: ``k_return``, or earlier where the recording
        (grown first if nearly full) would run out of rows; one row stays for :meth:`record_now`."""
        size = self.recording.t.size
        if size >= self.max_samples:
            return k_return
        if size - self.samples < 2:
            self._grow(min(self.max_samples, 2 * size))
            return self._span_end(k_return)
        # steps k0..k0 + j·per_sample record at most j + 1 samples
        rows = size - self.samples - 2
        return min(k_return, self.k + self.pending + rows * int(self.status["per_sample"]))

    def _grow(self, capacity: int) -> None:
        """Move the recorded samples into a recording of ``capacity`` rows."""
        count = self.samples
        grown = Recording.allocate(self.model, self.ls.state.size, self.ls.u.size, capacity)
        pgrown = self.platform.allocate_recording(capacity)
        for old, new in ((self.recording, grown), (self.precording, pgrown)):
            for name in old._fields:
                getattr(new, name)[:count] = getattr(old, name)[:count]
        self.recording, self.precording = grown, pgrown

    def step_control(self, u: np.ndarray) -> int:
        """Apply the accelerations u (|ν|,) for one control period in place of the controller.

        Runs ``mujoco.control_every`` physics steps through the platform's reference model and
        actuation (recording samples as :meth:`advance` does) and completes the last one, so
        that ``self.state`` is the state at the end of the period, not yet actuated. Returns
        the kernel's code: SAMPLE, or the event that stopped the period early (mjData then as
        :meth:`advance` leaves it). :meth:`advance` hands control back to the controller.

        A CHECK at the period's first step is not returned: that state is the one the last
        period ended on, which the caller has already judged; stopping there would leave the
        caller's clock one physics step behind the run's from then on.
        """
        self.ls.u[:] = np.asarray(u, dtype=float)
        self.status["external"] = True
        try:
            first = self.k + self.pending
            judged = not self.pending  # else the period starts after a step that stopped early
            last = first + self.layout.every - 1
            code = self.advance(last)
            if code == CHECK and judged and self.k == first:
                # the rest of the period; with one step per period, only finishing that step
                code = SAMPLE if first == last else self.advance(last)
        finally:
            self.status["external"] = False
        if code != SAMPLE:
            return code
        mujoco.mj_step2(self.model, self.data)  # what the kernel's next call would do first
        self.k, self.pending = last + 1, False
        if self.data.warning.number.any():
            return WARNING
        self._place()
        mujoco.mj_step1(self.model, self.data)  # positions and sensors only: repeated harmlessly
        self.read_state()
        return SAMPLE

    def record_now(self) -> int:
        """Record the current instant as a sample (unless it is already the last); its index."""
        st = self.status
        if st["last"] != self.k and self.samples < self.recording.t.size:
            _record_sample(
                self.recording,
                self.precording,
                self.k,
                self.consts,
                self.layout,
                self.views,
                self.ls,
                self.pmodel,
                self.pstate,
            )
        return self.samples - 1

    def reset_to_initial(self) -> None:
        """mjData back to the keyframe ``initial``, the state buffer to the initial state."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(names.INITIAL).id)
        moving.place_obstacles(self.model, self.data, self.scenario, 0.0)
        mujoco.mj_forward(self.model, self.data)
        self.ls.state[:] = self.scenario.initial_state

    def read_state(self) -> np.ndarray:
        """The model's state of mjData as it is now (after mj_step1 or mj_forward; the car's φ, σ
        as the loop has them)."""
        _read_state_now(self.layout, self.pmodel, self.mk, self.views, self.ls)
        moving.read_obstacles(self.movers, self.data.mocap_pos, self.data.mocap_quat)
        return self.ls.state.copy()

    def _place(self) -> None:
        """The moving obstacles at the time of step ``self.k`` (before its mj_step1)."""
        moving.place(self.movers, self.k * self.consts.h, self.data.mocap_pos, self.data.mocap_quat)

    def step_with(self, u: np.ndarray, nu_ref: tuple[float, float] | None = None) -> np.ndarray:
        """One physics step applying prescribed accelerations u (|ν|,) through the actuation.

        ``nu_ref`` = (v_ref, ω_ref) replaces the platform reference model's speeds (``wheeled``;
        there u1 is the drive feed-forward). Bypasses the controller and the reference update
        (tests and calibration); returns the state read before the step.
        """
        self._place()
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
        lay = self.layout
        return int(self.data.sensordata[lay.contact : lay.contact + lay.contacts].sum())

    def contact_names(self) -> list[str]:
        """'robot geom – environment geom' for each robot contact now in mjData."""
        m, d = self.model, self.data
        env = {m.body(names.ENVIRONMENT).id} | {
            m.body(moving.body_name(*b)).id for b in moving.moving_bodies(self.scenario)
        }
        out = []
        for i in range(d.ncon):
            g1, g2 = d.contact.geom[i]
            if env & {m.geom_bodyid[g1], m.geom_bodyid[g2]}:
                robot, other = (g1, g2) if m.geom_bodyid[g2] in env else (g2, g1)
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
        common = {name: getattr(self.recording, name)[:count].copy() for name in Recording._fields[2:-2]}
        return common | copy_rows(self.precording, count)

    def mocap_arrays(self) -> dict[str, np.ndarray]:
        """``mocap_pos`` (samples, moving, 3) and ``mocap_quat`` (samples, moving, 4): the moving
        obstacles' bodies at each sample (:mod:`mm_mujoco.sim.moving`; none: empty)."""
        if not self.scenario.moving:
            return {}
        count = self.samples
        return {name: getattr(self.recording, name)[:count].copy() for name in ("mocap_pos", "mocap_quat")}

    def summary_counts(self) -> dict[str, Any]:
        """Counters and maxima of the run so far (the summary's loop part)."""
        st, steps = self.status, max(self.steps, 1)
        names_ = self.platform.actuator_names(self.scenario.n)
        return {
            "controller_evaluations_per_step": st["evals"] / steps,
            "saturation_fraction": st["any_sat"] / steps,
            "saturation_by_actuator": {name: self.ls.sat_counts[a] / steps for a, name in enumerate(names_)},
            "max_lateral_slip": float(st["max_slip"]),
            "max_slip_ratio": float(st["max_ratio"]),
        }
