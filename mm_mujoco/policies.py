"""Policies for :class:`mm_mujoco.env.MobileManipulatorEnv`: the Lyapunov controller and baselines.

A policy maps an observation (the env's dict of named arrays) to an action u (n+2,).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .controller import control
from .env import ScenarioSource, action_bounds, resolve_scenario


class LbcsPolicy:
    """Theorem 1's controller as a policy: u = −(δ∘ν + G)/g with G = B(q)ᵀ∇_qL, at the observed state.

    The same function both backends' closed loops call (:func:`mm_mujoco.controller.control`), so
    stepping the environment with this policy is the ``mm-mujoco run`` closed loop.
    """

    def __init__(self, scenario: ScenarioSource = None) -> None:
        self.scenario = resolve_scenario(scenario)
        self._params = self.scenario.params

    def __call__(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        return control(self._params, observation["state"])


class ProportionalPolicy:
    """A hand-written baseline: steer the platform's velocity towards the target, damp the arm.

    v0 is driven to k·d·cos(heading error) and ω0 to k·(heading error), each by u = (ν_ref − ν)·gain,
    clipped to the action bounds; the link rates are damped to 0. It ignores every obstacle.
    """

    def __init__(self, scenario: ScenarioSource = None, gain: float = 1.0, rate: float = 5.0) -> None:
        self.scenario = resolve_scenario(scenario)
        self.gain, self.rate = gain, rate
        self._bound = action_bounds(self.scenario)

    def __call__(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        nu, theta = observation["nu"], observation["theta"]
        to_target = observation["target"] - observation["ee"]
        error = np.arctan2(to_target[1], to_target[0]) - theta[0]
        error = (error + np.pi) % (2 * np.pi) - np.pi
        speed = min(self.gain * float(np.hypot(*to_target)), 0.5 * self.scenario.v_max) * np.cos(error)
        reference = np.zeros_like(nu)
        reference[0], reference[1] = speed, self.gain * error
        return np.clip(self.rate * (reference - nu), -self._bound, self._bound)


class RandomPolicy:
    """Uniform random accelerations within ``scale`` × the action bounds (seeded generator)."""

    def __init__(self, scenario: ScenarioSource = None, seed: int = 0, scale: float = 0.01) -> None:
        self.scenario = resolve_scenario(scenario)
        self._bound = scale * action_bounds(self.scenario)
        self._rng = np.random.default_rng(seed)

    def __call__(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        return self._rng.uniform(-self._bound, self._bound)
