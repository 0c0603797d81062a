"""A Gymnasium adapter of :class:`mm_mujoco.envs.env.MobileManipulatorEnv` (``pip install '.[gym]'``).

``gymnasium.make("mm_mujoco/MobileManipulator-v0", config=..., backend=..., platform=...,
render_mode="rgb_array")``: the same action (u, a ``Box``), observations (a ``Dict`` of ``Box``),
reward and episode end; ``terminated`` for reached, stalled, collision, constraint_violation and
diverged, ``truncated`` for timeout; ``info`` holds ``outcome``, ``message`` and ``time``.

``reset(seed=s)`` draws Table II layout ``s`` (it replaces ``obstacles.random.seed``) when the config
has an ``obstacles.random`` block, and only seeds ``np_random`` otherwise.

The id is registered when this module is imported (``import mm_mujoco.envs.gym_env``), or in one line by
``gymnasium.make("mm_mujoco.envs.gym_env:mm_mujoco/MobileManipulator-v0")``; ``import mm_mujoco`` alone does
not import Gymnasium (the package's only import-time side effect stays the ``MUJOCO_GL`` default).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from mm_mujoco.config.load import bundled_config_path, load_yaml
from mm_mujoco.envs.env import MobileManipulatorEnv, RewardFn, ScenarioSource, lyapunov_decrease
from mm_mujoco.scenario import Scenario

ENV_ID = "mm_mujoco/MobileManipulator-v0"


def _has_random_layout(config: ScenarioSource) -> bool:
    if isinstance(config, Scenario):
        return False
    raw = dict(config) if isinstance(config, Mapping) else load_yaml(config or bundled_config_path())
    return isinstance((raw.get("obstacles") or {}).get("random"), dict)


class MobileManipulatorGymEnv(gymnasium.Env):
    """:class:`MobileManipulatorEnv` behind Gymnasium's ``reset``/``step``/``render``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        config: ScenarioSource = None,
        backend: str = "mujoco",
        platform: str = "wheeled",
        render_mode: str | None = None,
        reward: RewardFn = lyapunov_decrease,
        size: tuple[int, int] = (640, 480),
        camera: str = "overview",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode, self.size, self.camera = render_mode, size, camera
        self._config = config
        self._options: dict[str, Any] = {"backend": backend, "platform": platform, "reward": reward}
        self._layouts = _has_random_layout(config)
        self.env = MobileManipulatorEnv(config, **self._options)
        spec = self.env.action_spec()
        self.action_space = spaces.Box(spec.minimum, spec.maximum, dtype=np.float64)
        self.observation_space = spaces.Dict({
            name: spaces.Box(-np.inf, np.inf, shape=s.shape, dtype=np.float64)
            for name, s in self.env.observation_spec().items()
        })  # fmt: skip

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None and self._layouts:
            self.env.close()
            self.env = MobileManipulatorEnv(self._config, seed=seed, **self._options)
        return self.env.reset().observation, self._info()

    def step(self, action: Any):
        step = self.env.step(action)
        if step.first():
            raise gymnasium.error.ResetNeeded("step: the episode has ended; call reset() first")
        terminated = step.last() and step.discount == 0.0
        truncated = step.last() and not terminated
        return step.observation, float(step.reward), bool(terminated), bool(truncated), self._info()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        width, height = self.size
        return self.env.render(height=height, width=width, camera_id=self.camera)

    def close(self) -> None:
        self.env.close()

    def _info(self) -> dict[str, Any]:
        outcome = self.env.outcome
        return {"outcome": None if outcome is None else str(outcome), "message": self.env.message,
                "time": self.env.t}  # fmt: skip


def register() -> None:
    """Register :data:`ENV_ID` with Gymnasium (idempotent)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=f"{__name__}:MobileManipulatorGymEnv")


register()
