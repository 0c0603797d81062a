"""The scenario as a ``dm_env.Environment``: step the robot yourself, with any policy.

``MobileManipulatorEnv(scenario=None, backend="mujoco", platform="wheeled", seed=None)``

- **Action**: the robot model's control u (``u_names``): for the paper's model (u1, u2, u3..u_{n+2}),
  the accelerations (v̇0, ω̇0, ω̇1..ω̇n) of system (2); for ``robot.model: car`` (u1, u3..u_{n+2}),
  no ω̇0 (the car's steering φ and gear σ follow the model's own laws from G at each interval's
  start, as in ``mm-mujoco run``) — held for one control interval
  (:func:`mm_mujoco.envs.stepping.control_interval`, 2 ms by default), declared as a ``BoundedArray``
  with |u_r| ≤ δ_r·ν_r,max (the acceleration that stops the largest allowed speed within the
  damping time 1/δ_r; LbcsPolicy was never clipped over the paper episode). An action outside the
  bounds is clipped to them (``clipped_steps`` counts such steps); a NaN or infinite entry is
  refused (a ValueError naming the entry), the step not taken.
- **Observation**: a dict of named float64 arrays — ``state`` (the model's ``state_names``: 2n+5 for
  the paper, 2n+6 for the car), its parts ``ee`` (2), ``theta`` (n+1), ``nu`` (|ν|: n+2, the car
  n+1); ``control_state`` (as ``state``: where the controller starts a period, the measured
  configuration with the platform's reference speeds on the ``wheeled`` car, else ``state``);
  ``target`` (2: the active target the controller steers to, a route's current waypoint when the
  backend follows one, else the target centre), ``pull`` (the active leg's divisor of the drive's δ:
  the controller's δ of v0 is ``gains.delta`` / pull; > 1 only on a route's intermediate legs
  with ``guidance.pull`` > 1), ``distance`` (end-effector to the target centre [m]),
  ``L`` (the Lyapunov function), ``min_W``, ``min_EO``, ``min_RO``, ``min_S``, ``min_U`` (the minimum
  of each avoidance family; +inf for a family the scenario has none of) and ``time`` [s].
- **Reward**: −ΔL per step by default (``L`` before the step minus ``L`` after it: positive while L
  falls, as Theorem 1 makes it); pass ``reward=f(previous, current, outcome)`` to replace it.
- **Episode end**: the outcomes of ``mm-mujoco run`` — ``reached``, ``stalled``, ``collision``,
  ``constraint_violation``, ``diverged`` end it as a termination (discount 0); ``timeout`` (sim.t_max)
  as a truncation (discount 1). ``outcome`` and ``message`` say which, ``t_final`` when (for a stall
  when the robot came to rest, :func:`mm_mujoco.outcomes.final_time`, from the configurations the
  environment keeps every ``sim.output_dt``). ``step()`` after the last step starts a new episode,
  as dm_env requires.
- ``physics`` (the dm_control ``Physics``) and ``render()`` give RGB frames from any camera.

``seed`` replaces ``obstacles.random.seed``: a new Table II layout (the scenario needs a ``random`` block).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, cast

import dm_env
import numpy as np
from dm_env import specs

from mm_mujoco import outcomes
from mm_mujoco.config.load import load_scenario
from mm_mujoco.envs.stepping import STEPPERS
from mm_mujoco.errors import ConfigError
from mm_mujoco.guidance.legs import Legs
from mm_mujoco.lbcs.potentials import FAMILIES
from mm_mujoco.outcomes import Outcome
from mm_mujoco.robot_models import model_of
from mm_mujoco.robot_models.moving import MovingLoop
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim.platforms import get_platform

ScenarioSource = str | Path | Mapping[str, Any] | Scenario | None
Observation = dict[str, np.ndarray]
RewardFn = Callable[[Observation, Observation, Outcome | None], float]
BACKENDS = STEPPERS.names()


def lyapunov_decrease(previous: Observation, current: Observation, outcome: Outcome | None) -> float:
    """The default reward, −ΔL = L(before) − L(after) (> 0 while the robot descends L)."""
    return float(previous["L"] - current["L"])


def resolve_scenario(scenario: ScenarioSource, seed: int | None = None) -> Scenario:
    """A resolved :class:`Scenario` from a config path, a mapping, a Scenario or None (bundled paper);
    ``seed`` replaces ``obstacles.random.seed`` (not possible for an already resolved Scenario)."""
    if isinstance(scenario, Scenario):
        if seed is not None:
            raise ConfigError(
                "seed: needs a config path or mapping with obstacles.random, not a resolved Scenario"
            )
        return scenario
    return load_scenario(scenario, seed=seed)


def observation_spec(scenario: Scenario) -> dict[str, specs.Array]:
    """The named observation arrays (see the module doc) with their shapes, sized by the robot
    model (``robot.model``: the paper's 2n+5 state, the car's 2n+6)."""
    n, model = scenario.n, model_of(scenario)
    dim = model.state_dim(n)
    shapes = {
        "state": (dim,),
        "ee": (2,),
        "theta": (n + 1,),
        "nu": (len(model.nu_labels(n)),),
        "control_state": (dim,),
        "target": (2,),
        "pull": (),
        "distance": (),
        "L": (),
        **{f"min_{f}": () for f in FAMILIES},
        "time": (),
    }
    return {name: specs.Array(shape, np.float64, name=name) for name, shape in shapes.items()}


def action_bounds(scenario: Scenario) -> np.ndarray:
    """|u_r| ≤ δ_r·ν_r,max (|ν|,): braking the largest allowed speed within the damping time 1/δ_r."""
    model = model_of(scenario)
    return np.asarray(model.delta(model.kernel_args(scenario)) * model.nu_bounds(scenario), dtype=float)


class MobileManipulatorEnv(dm_env.Environment):
    """The mobile manipulator among its obstacles (module doc: action, observation, reward, end)."""

    def __init__(
        self,
        scenario: ScenarioSource = None,
        backend: str = "mujoco",
        platform: str = "wheeled",
        seed: int | None = None,
        reward: RewardFn = lyapunov_decrease,
    ) -> None:
        stepper = STEPPERS.get(backend)
        platform_object = get_platform(platform, field="platform")
        self.backend, self.platform, self._reward = backend, platform, reward
        self.scenario = resolve_scenario(scenario, seed)
        self._stepper = stepper.make(self.scenario, platform_object)
        self._model = model_of(self.scenario)
        self._avoid_args = self._model.avoidance_args(self._model.kernel_args(self.scenario))
        self._bound = action_bounds(self.scenario)
        self._max_steps = max(1, math.ceil(self.scenario.sim.t_max / self._stepper.dt - 1e-9))
        self._per_sample = max(1, round(self.scenario.sim.output_dt / self._stepper.dt))
        # t and q every sim.output_dt: when a stall came to rest (outcomes.final_time)
        self._samples: tuple[list[float], list[np.ndarray]] = ([], [])
        self._observation: Observation | None = None
        self._legs = Legs.of(self.scenario)
        self._leg_args = self._model.kernel_args(self.scenario)  # the active leg's (_follow_leg)
        self._moving: MovingLoop | None = None  # the active leg's obstacles at t, when they move
        self._needs_reset = True
        self.outcome: Outcome | None = None
        self.message = ""
        self.t_final: float | None = None
        self.clipped_steps = 0

    # ------------------------------------------------------------------ dm_env interface
    def reset(self) -> dm_env.TimeStep:
        self._stepper.reset()
        self._legs = Legs.of(self.scenario)
        self._follow_leg()
        self.outcome, self.message, self.t_final, self.clipped_steps = None, "", None, 0
        self._needs_reset = False
        self._observation = self._observe()
        self._samples = ([], [])
        self._keep_sample(always=True)
        return dm_env.restart(self._observation)

    def step(self, action: Any) -> dm_env.TimeStep:
        if self._needs_reset:
            return self.reset()
        u = self._clip(action)
        previous = cast(Observation, self._observation)  # set by reset()
        ending = self._stepper.step(u)
        self._keep_sample()
        outcome, message = self._ending(ending)  # may hand over to the next leg of a route
        current = self._observe()
        self._observation = current
        reward = self._reward(previous, current, outcome)
        if outcome is None:
            return dm_env.transition(reward, current)
        self.outcome, self.message, self._needs_reset = outcome, message, True
        self._stepper.finish()
        if outcome == Outcome.TIMEOUT:
            return dm_env.truncation(reward, current)
        return dm_env.termination(reward, current)

    def observation_spec(self) -> dict[str, specs.Array]:
        return observation_spec(self.scenario)

    def action_spec(self) -> specs.BoundedArray:
        names = " ".join(self.u_names)
        return specs.BoundedArray(self._bound.shape, np.float64, -self._bound, self._bound, name=names)

    # ------------------------------------------------------------------ extras
    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self._stepper.t

    @property
    def state(self) -> np.ndarray:
        """The model's state now (a copy; ``robot_models`` ``state_names``)."""
        return np.array(self._stepper.state)

    @property
    def state_names(self) -> tuple[str, ...]:
        """The columns of ``state`` (as ``trajectory.npz`` ``state_names``)."""
        return self._model.state_names(self.scenario.n)

    @property
    def u_names(self) -> tuple[str, ...]:
        """The entries of the action (as ``trajectory.npz`` ``u_names``)."""
        return self._model.u_names(self.scenario.n)

    @property
    def control_interval(self) -> float:
        """Seconds each action is held."""
        return self._stepper.dt

    @property
    def physics(self) -> Any:
        """The dm_control ``Physics`` of the MuJoCo scene (posed from the paper state for ``ode``)."""
        return self._stepper.physics

    def render(self, height: int = 480, width: int = 640, camera_id: int | str = "overview") -> np.ndarray:
        """An RGB frame (height, width, 3) uint8 of the scene now, as ``physics.render`` gives."""
        return self.physics.render(height=height, width=width, camera_id=camera_id)

    def close(self) -> None:
        close = getattr(self._stepper, "close", None)
        if close is not None:
            close()

    # ------------------------------------------------------------------ internals
    def _clip(self, action: Any) -> np.ndarray:
        """The action as the bounds allow it; a non-finite entry is refused, never clipped (the
        step is not taken)."""
        try:
            u = np.asarray(action, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ConfigError(f"action: expected {self._bound.size} numbers, got {action!r:.60}") from None
        if u.shape != self._bound.shape:
            size = self._bound.size
            names = ", ".join(self.u_names)
            raise ConfigError(f"action: shape {u.shape} is not ({size},) ({names})")
        if not np.all(np.isfinite(u)):
            i = int(np.argmin(np.isfinite(u)))
            raise ConfigError(f"action: {self.u_names[i]} (entry {i}) is {u[i]}; an action must be finite")
        clipped = np.clip(u, -self._bound, self._bound)
        if np.any(clipped != u):
            self.clipped_steps += 1
        return clipped

    def _observe(self) -> Observation:
        sc, x = self.scenario, np.array(self._stepper.state, dtype=float)
        n = sc.n
        minima = self._minima(x)
        lyap = self._model.evaluate(self._args_now(), x).L if np.all(np.isfinite(x)) else math.nan
        scalars = {
            "distance": math.hypot(*(x[:2] - sc.target_center)),
            "L": lyap,
            **{f"min_{f}": minima[i] for i, f in enumerate(FAMILIES)},
            "pull": self._legs.pull,
            "time": self._stepper.t,
        }
        obs = {
            "state": x,
            "ee": x[:2].copy(),
            "theta": x[2 : n + 3].copy(),
            "nu": x[self._model.nu_slice(n)].copy(),
            "control_state": self._stepper.control_state(),
            "target": np.array(self._stepper.target, dtype=float),
        }
        obs.update({name: np.array(value, dtype=np.float64) for name, value in scalars.items()})
        return obs

    def _follow_leg(self) -> None:
        """Hand the stepper the active leg's problem, and keep its kernel arguments for L (built
        once per leg, not at every step)."""
        leg = self._legs.leg_scenario()
        self._stepper.set_leg(leg)
        self._leg_args = self._model.kernel_args(self.scenario, leg.params)
        self._moving = MovingLoop(leg, self._leg_args) if self.scenario.moving else None

    def _args_now(self) -> tuple:
        """The active leg's kernel arguments with the obstacles where they are at the time now."""
        if self._moving is None:
            return self._leg_args
        return self._moving.at(self._stepper.t)[1]

    def _keep_sample(self, always: bool = False) -> None:
        """Keep the configuration every ``sim.output_dt`` (and at the end), as a run records it."""
        if always or self._stepper.steps % self._per_sample == 0:
            self._samples[0].append(self._stepper.t)
            self._samples[1].append(np.array(self._stepper.state[: self.scenario.n + 3], dtype=float))

    def _minima(self, x: np.ndarray) -> np.ndarray:
        """(5,) the minimum of each avoidance family now (moving obstacles where they are at t)."""
        if not np.all(np.isfinite(x)):
            return np.full(5, np.nan)
        if self._moving is not None:
            return self._moving.family_minima(self._stepper.t, x)
        return self._model.family_minima(self._avoid_args, x)

    def _ending(self, ending: outcomes.Ending | None) -> tuple[Outcome | None, str]:
        """The backend's own ending, else the rules of ``mm-mujoco run`` (the active leg's rules,
        ``legs.rules``, and a route's hand-overs, :meth:`~mm_mujoco.guidance.legs.Legs.step_end`;
        among moving obstacles the guidance's replanning and evasion,
        :meth:`~mm_mujoco.guidance.legs.Legs.replan`), else the timeout. Every state is checked,
        in time order, as the rules require."""
        if ending is not None:
            self.t_final = self._stepper.t
            return ending.outcome, ending.message
        sc, x, t = self.scenario, np.array(self._stepper.state), self._stepper.t
        minima = self._minima(x)
        ending, next_leg = self._legs.step_end(x, t, self._legs.rules.check(t, x, minima))
        if ending is None and not next_leg and self._moving is not None:
            # guidance.replan and guidance.evade look at the moving obstacles as a run's do
            next_leg = self._legs.replan(t, x.copy(), self._stepper.obstacle_poses())
        if next_leg:
            self._follow_leg()
        if ending is None and self._stepper.steps >= self._max_steps:
            ending = outcomes.Ending(Outcome.TIMEOUT, "")
        if ending is None:
            return None, ""
        if self._samples[0][-1] != t:
            self._keep_sample(always=True)
        times, configs = (np.array(part) for part in self._samples)
        self.t_final = outcomes.final_time(ending.outcome, sc, times, configs, self._legs.switch_times)
        message = ending.message or outcomes.describe(ending.outcome, sc, x, minima, t, self.t_final)
        return ending.outcome, message
