"""A backend advanced one control interval at a time with an externally supplied control u.

What :class:`mm_mujoco.envs.env.MobileManipulatorEnv` steps. Each stepper holds the robot model's state
(the paper's x = (x, y, θ0..θn, v0, ω0..ωn) of system (2), or the car's), the time, and applies u —
the accelerations ν̇ — held constant over one control interval :func:`control_interval`; a model's
extra states (the car's φ, σ) follow its own laws from G at the interval's start.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np
from numba import njit

from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.lbcs.motion import ObstaclePoses
from mm_mujoco.outcomes import Ending
from mm_mujoco.registry import Registry
from mm_mujoco.robot_models import model_of
from mm_mujoco.robot_models.loop import advance as advance_model
from mm_mujoco.robot_models.moving import MovingLoop
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim.platforms.base import control_start


def control_interval(scenario: Scenario) -> float:
    """Seconds one action is held: the MuJoCo controller's period, ``mujoco.timestep ×
    mujoco.control_every`` (2 ms by default), used by both backends so their environments agree."""
    return scenario.mujoco.timestep * scenario.mujoco.control_every


class Stepper(Protocol):
    """One backend under external control."""

    scenario: Scenario
    dt: float  # control interval [s]
    t: float  # simulated time [s]
    steps: int  # control intervals since reset
    state: np.ndarray  # the model's state (robot_models state_names)

    def reset(self) -> None: ...

    def control_state(self) -> np.ndarray:
        """The state the controller starts a period from (the measured one, or for a platform
        with a reference model the measured configuration with the reference speeds)."""
        ...

    @property
    def physics(self) -> Any:
        """A dm_control ``Physics`` showing the robot as it is now."""
        ...

    def step(self, u: np.ndarray) -> Ending | None:
        """Hold u for one interval; an :class:`Ending` when the backend itself ends the run
        (MuJoCo contact, warning or non-finite state), else None."""
        ...

    def finish(self) -> None:
        """The episode has ended."""
        ...

    @property
    def target(self) -> np.ndarray:
        """The active target (2,) the controller steers to now."""
        ...

    def set_leg(self, leg: Scenario) -> None:
        """Hand the controller a route leg's problem: its target (the next waypoint) and δ
        (:meth:`mm_mujoco.guidance.legs.Legs.leg_scenario`)."""
        ...

    def obstacle_poses(self) -> ObstaclePoses | None:
        """The moving obstacles where the controller has them now (None for a fixed layout)."""
        ...


SUBSTEPS = 4  # RK4 steps per control interval (ideal model)


def scene_physics(scenario: Scenario, platform: str) -> Any:
    """A dm_control ``Physics`` of the scenario's MuJoCo scene (for rendering and inspection)."""
    from dm_control import mjcf as dm_mjcf

    from mm_mujoco.sim.mjcf import build_model

    return dm_mjcf.Physics.from_mjcf_model(build_model(scenario, platform))


def pose_ideal(physics: Any, scenario: Scenario, state: np.ndarray, t: float = 0.0) -> None:
    """Put the ``ideal`` platform model in the configuration q of a paper state (positions only):
    its slides hold the rear axle, at the platform centre p_0 (eq. 3) − (ℓ0/2)e(θ0); moving
    obstacles (mocap bodies) where they are at time ``t``."""
    from mm_mujoco.sim.moving import place_obstacles

    n = scenario.n
    q = np.ascontiguousarray(state[: n + 3], dtype=float)
    heading = np.array([np.cos(q[2]), np.sin(q[2])])
    rear = body_centres(q, scenario.params.lengths)[0] - 0.5 * scenario.platform_length * heading
    qpos = physics.named.data.qpos
    qpos["platform_x"], qpos["platform_y"], qpos["platform_yaw"] = rear[0], rear[1], q[2]
    for k in range(1, n + 1):
        qpos[f"joint{k}"] = q[2 + k]
    place_obstacles(physics.model.ptr, physics.data.ptr, scenario, t)
    physics.forward()


class IdealStepper:
    """The ideal model, system (2): over each interval ν̇ = u exactly and q̇ = B(q)ν by RK4 in numba
    (the robot model's :meth:`~mm_mujoco.robot_models.base.RobotModel.held_step`: the car's
    q̇ = B_car(q, φ)ν, with φ and σ by its laws from G held at the interval's start).

    :data:`SUBSTEPS` = 4 is converged: over a 5 s paper episode under LbcsPolicy the state differs
    by 1.6e-13 from 16 substeps, while scipy's LSODA per interval (rtol 1e-8) differs by 7e-7 and
    costs ~20× more."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.dt = control_interval(scenario)
        self._model = model_of(scenario)
        self._physics: Any = None
        self.set_leg(scenario)
        self.reset()

    @property
    def physics(self) -> Any:
        """The ``ideal`` platform scene posed at the current state and time (built on first use)."""
        if self._physics is None:
            self._physics = scene_physics(self.scenario, "ideal")
        if np.all(np.isfinite(self.state)):
            pose_ideal(self._physics, self.scenario, self.state, self.t)
        return self._physics

    def reset(self) -> None:
        self.steps = 0
        self.t = 0.0
        self.state = np.array(self.scenario.initial_state, dtype=float)

    def control_state(self) -> np.ndarray:
        return self.state.copy()

    def finish(self) -> None:
        """The episode has ended (nothing to record: the environment's observations are the record)."""

    @property
    def target(self) -> np.ndarray:
        return self._target

    def set_leg(self, leg: Scenario) -> None:
        self._target = np.array(leg.target_center, dtype=float)
        params = leg.params._replace(target=self._target)
        self._args = self._model.kernel_args(leg, params)
        # moving obstacles: posed at each interval's start (the car's φ, σ laws read G there)
        self._moving = MovingLoop(leg, self._args) if leg.moving else None

    def obstacle_poses(self) -> ObstaclePoses | None:
        return None if self._moving is None else self._moving.at(self.t)[0]

    def step(self, u: np.ndarray) -> Ending | None:
        u = np.ascontiguousarray(u, dtype=float)
        args = self._args if self._moving is None else self._moving.at(self.t)[1]
        self.state = self._model.held_step(args, self.state, u, self.dt, SUBSTEPS)
        self.steps += 1
        self.t = self.steps * self.dt  # no drift from summing dt
        return None


@njit(cache=True)
def _control_start_now(pm, ps, start):
    """The platform's control_start hook (numba dispatches on the type of pm) from Python."""
    control_start(pm, ps, start)


@njit(cache=True)
def _advance_now(mk, state, h):
    """The model's advance hook (numba dispatches on the type of mk) from Python."""
    advance_model(mk, state, h)


class MujocoStepper:
    """The MuJoCo closed loop with the controller replaced by the supplied u: each step runs one
    control period (``mujoco.control_every`` physics steps) through the platform's reference model
    and actuation (:meth:`mm_mujoco.sim.loop.ClosedLoop.step_control`), recording samples as
    ``mm-mujoco run`` does; ``state`` is read from mjData at the end of the period."""

    def __init__(self, scenario: Scenario, platform: str) -> None:
        self.scenario, self.platform = scenario, platform
        self.dt = control_interval(scenario)
        self._physics: Any = None
        self.reset()

    def reset(self) -> None:
        from mm_mujoco.sim.loop import ClosedLoop

        self.loop = ClosedLoop(self.scenario, self.platform)
        self.loop.reset_to_initial()
        self.loop.read_state()  # the state as measured from mjData, as the run's first sample
        self.state = self._read()
        self.steps = 0
        self.t = 0.0

    def finish(self) -> None:
        """Record the last instant as ``mm-mujoco run`` does at its end (``loop.recording``)."""
        self.loop.record_now()

    @property
    def target(self) -> np.ndarray:
        """The loop's active target (moved along a route by the guidance, when there is one)."""
        return np.array(self.loop.target)

    def set_leg(self, leg: Scenario) -> None:
        self.loop.set_leg(leg)

    def obstacle_poses(self) -> ObstaclePoses | None:
        """As the loop reads them from its mocap bodies (what the run's guidance is given)."""
        return self.loop.obstacle_poses()

    def _read(self) -> np.ndarray:
        """The state now: the loop's, with the model's extra states (the car's φ, σ) moved over the
        last physics step as the loop's next step will (q and ν are measured, φ and σ integrated)."""
        state = np.array(self.loop.state)
        if self.loop.status["evals"] > 0:
            _advance_now(self.loop.mk, state, self.scenario.mujoco.timestep)
        return state

    def control_state(self) -> np.ndarray:
        start = self.state.copy()
        _control_start_now(self.loop.pmodel, self.loop.pstate, start)
        return start

    def step(self, u: np.ndarray) -> Ending | None:
        from mm_mujoco.outcomes import contact, mujoco_warning, non_finite
        from mm_mujoco.sim import loop as ml

        loop = self.loop
        code = loop.step_control(np.ascontiguousarray(u, dtype=float))
        self.steps += 1
        self.t = loop.k * self.scenario.mujoco.timestep
        self.state = self._read()
        if code == ml.WARNING:
            return mujoco_warning(loop.warnings(), self.t)
        if code == ml.CONTACT:
            return contact(loop.contact_names(), self.t)
        if code == ml.NONFINITE:
            return non_finite(self.t)
        return None  # SAMPLE or CHECK: the environment applies the shared rules to the state

    @property
    def model(self) -> Any:
        """The loop's ``mujoco.MjModel``."""
        return self.loop.model

    @property
    def data(self) -> Any:
        """The loop's ``mujoco.MjData`` (what the physics steps)."""
        return self.loop.data

    @property
    def physics(self) -> Any:
        """A dm_control ``Physics`` holding a copy of the loop's mjData as it is now."""
        import mujoco
        from dm_control.mujoco import Physics, wrapper

        if self._physics is None or self._physics.model.ptr is not self.loop.model:
            self._physics = Physics(wrapper.MjData(wrapper.MjModel(self.loop.model)))
        mujoco.mj_copyData(self._physics.data.ptr, self.loop.model, self.loop.data)
        mujoco.mj_forward(self._physics.model.ptr, self._physics.data.ptr)
        return self._physics


class StepperKind(NamedTuple):
    """How the environment steps one backend (``backend`` argument)."""

    name: str
    make: Callable[[Scenario, Any], Stepper]  # (scenario, platform) -> stepper


STEPPERS: Registry[StepperKind] = Registry(
    "backend",
    [
        StepperKind("ode", lambda scenario, platform: IdealStepper(scenario)),
        StepperKind("mujoco", MujocoStepper),
    ],
)
