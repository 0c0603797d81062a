"""Policies for :class:`mm_mujoco.envs.env.MobileManipulatorEnv`: the Lyapunov controller and baselines.

A policy maps an observation (the env's dict of named arrays) to an action u (the robot model's ``u_names``: n+2
for the paper's model, n+1 for the car).
"""  # noqa: E501

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from mm_mujoco.envs.env import ScenarioSource, action_bounds, resolve_scenario
from mm_mujoco.envs.stepping import control_interval
from mm_mujoco.guidance.legs import drive_delta
from mm_mujoco.robot_models import model_of
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim import moving
from mm_mujoco.sim.kernel import _velocity_flow


class LbcsPolicy:
    """Theorem 1's controller, u = −(δ∘ν + G)/g with G = B(q)ᵀ∇_qL, as the MuJoCo closed loop
    applies it over one control period: the mean of u along the controller's own velocity flow
    ν̇ = u(q, ν) from the observed ``control_state`` at its frozen configuration q, over the
    control interval (sub-stepped so that no speed crosses its bound; one evaluation once u is
    moderate), towards the observed (active) ``target``. Moving obstacles are where they are at
    the observed ``time``, placed and read back as the loop reads its mocap bodies
    (:mod:`mm_mujoco.sim.moving`; with ``compensation: cancel`` their known velocities too).

    It is the loop's own kernel (:mod:`mm_mujoco.sim.loop`), so with ``backend="mujoco"`` the
    environment stepped by this policy is the ``mm-mujoco run`` closed loop.
    """

    def __init__(self, scenario: ScenarioSource = None) -> None:
        self.scenario = resolve_scenario(scenario)
        self._horizon = control_interval(self.scenario)
        self._model = model_of(self.scenario)
        self._scratch = np.empty(self._model.state_dim(self.scenario.n))
        self._obstacles, self._movers, self._mocap = _obstacles_as_the_loop_reads_them(self.scenario)

    def __call__(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        sc = self.scenario
        target = np.asarray(observation["target"], dtype=float)
        if sc.moving:
            moving.place(self._movers, float(observation["time"]), *self._mocap)
            moving.read_obstacles(self._movers, *self._mocap)
        params = sc.params._replace(
            **self._obstacles, target=target, delta=drive_delta(sc.params.delta, float(observation["pull"]))
        )
        args = self._model.kernel_args(sc, params)
        start = np.ascontiguousarray(observation["control_state"], dtype=float)
        mk = self._model.loop_model(args)
        return _velocity_flow(mk, sc.n + 3, start, self._scratch, self._horizon, args, self._movers, target)[
            0
        ]


def _obstacles_as_the_loop_reads_them(scenario: Scenario) -> tuple[dict[str, np.ndarray], Any, tuple]:
    """The controller's obstacle arrays, the loop's moving-obstacle record over them
    (:class:`mm_mujoco.sim.moving.Movers`) and mocap arrays of its own to place them in (the
    model's mocap ids; a fixed layout has none and needs no model)."""
    arrays = moving.obstacle_arrays(scenario)
    model = None
    if scenario.moving:
        from mm_mujoco.sim.mjcf import compile_model

        model = compile_model(scenario)
    count = 0 if model is None else model.nmocap
    return arrays, moving.movers(model, scenario, arrays), (np.zeros((count, 3)), np.zeros((count, 4)))


class ProportionalPolicy:
    """A hand-written baseline: steer the platform's velocity towards the target, damp the arm.

    v0 is driven to k·d·cos(heading error) and ω0 to k·(heading error), each by u = (ν_ref − ν)·gain,
    clipped to the action bounds; the link rates are damped to 0. It ignores every obstacle. The car
    model has no ω0 (its yaw is v0 tan φ/ℓ0): there only v0 is driven.
    """

    def __init__(self, scenario: ScenarioSource = None, gain: float = 1.0, rate: float = 5.0) -> None:
        self.scenario = resolve_scenario(scenario)
        self.gain, self.rate = gain, rate
        self._bound = action_bounds(self.scenario)
        labels = model_of(self.scenario).nu_labels(self.scenario.n)
        # the car model has no ω0 in ν: its steering follows the controller's G, so only v0 is driven
        self._yaw_index = labels.index("ω0") if "ω0" in labels else None

    def __call__(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        nu, theta = observation["nu"], observation["theta"]
        to_target = observation["target"] - observation["ee"]
        error = np.arctan2(to_target[1], to_target[0]) - theta[0]
        error = (error + np.pi) % (2 * np.pi) - np.pi
        speed = min(self.gain * float(np.hypot(*to_target)), 0.5 * self.scenario.v_max) * np.cos(error)
        reference = np.zeros_like(nu)
        reference[0] = speed
        if self._yaw_index is not None:
            reference[self._yaw_index] = self.gain * error
        return np.clip(self.rate * (reference - nu), -self._bound, self._bound)


class RandomPolicy:
    """Uniform random accelerations within ``scale`` × the action bounds (seeded generator)."""

    def __init__(self, scenario: ScenarioSource = None, seed: int = 0, scale: float = 0.01) -> None:
        self.scenario = resolve_scenario(scenario)
        self._bound = scale * action_bounds(self.scenario)
        self._rng = np.random.default_rng(seed)

    def __call__(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        return self._rng.uniform(-self._bound, self._bound)
