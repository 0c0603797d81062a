"""What the MuJoCo backend records beyond the core arrays: :class:`MujocoRecording`, a frozen record.

Its per-sample fields are ``trajectory.npz`` arrays of the same names and :meth:`MujocoRecording.to_json`
is the backend's part of ``summary.json`` (names and order are the public run-directory contract,
:mod:`mm_mujoco.runs.results`). The platform's own part is typed by the platform object
(:mod:`mm_mujoco.sim.platforms`): its recording tuple (``Platform.extra_arrays``), its summary keys
(``Platform.summary_keys``) and its actuator order (``Platform.actuator_names``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np


@dataclass(frozen=True)
class MujocoRecording:
    """A MuJoCo run's recording. Per sample (T rows): ``qpos`` (T, nq), ``qvel`` (T, nv), ``ctrl``
    (T, nu), ``u_applied`` (T, |ν|) the u the controller applied, ``contacts`` (T,) robot contacts,
    ``lateral_slip`` (T,) rear-axle sideways speed [m/s], ``saturated`` (T, nu) bool per actuator
    (columns in :attr:`actuators` order), ``platform_arrays`` the platform's recording tuple.
    Per run: the physics step, control ratio, step count, controller evaluations per step, real-time
    factor, saturation (fraction of steps, any and per actuator), max slip and slip ratio, max
    contacts, and ``platform_summary`` (the platform's ``summary_keys``)."""

    platform: str
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    u_applied: np.ndarray
    contacts: np.ndarray
    lateral_slip: np.ndarray
    saturated: np.ndarray
    platform_arrays: NamedTuple
    timestep: float
    control_every: int
    physics_steps: int
    controller_evaluations_per_step: float
    real_time_factor: float | None
    saturation_fraction: float
    saturation_by_actuator: Mapping[str, float]
    max_lateral_slip: float
    max_slip_ratio: float
    max_contacts: int
    platform_summary: Mapping[str, Any]

    SAMPLE_ARRAYS: ClassVar[tuple[str, ...]] = (
        "qpos", "qvel", "ctrl", "u_applied", "contacts", "lateral_slip", "saturated",
    )  # fmt: skip
    RUN_KEYS: ClassVar[tuple[str, ...]] = (
        "timestep", "control_every", "physics_steps", "controller_evaluations_per_step",
        "real_time_factor", "saturation_fraction", "saturation_by_actuator", "max_lateral_slip",
        "max_slip_ratio", "max_contacts",
    )  # fmt: skip

    @property
    def actuators(self) -> tuple[str, ...]:
        """Actuator names in column order of ``ctrl``/``saturated``, from the platform object."""
        from mm_mujoco.sim.platforms import get_platform

        platform = get_platform(self.platform)
        return platform.actuator_names(self.ctrl.shape[1] - len(platform.gear_actuators))

    def arrays(self) -> dict[str, np.ndarray]:
        """The ``trajectory.npz`` extras: the common per-sample arrays, then the platform's."""
        out = {name: getattr(self, name) for name in self.SAMPLE_ARRAYS}
        return out | dict(self.platform_arrays._asdict())

    def to_json(self) -> dict[str, Any]:
        """The backend's ``summary.json`` keys: platform, the run keys, the platform's keys."""
        out: dict[str, Any] = {"platform": self.platform}
        out.update({key: getattr(self, key) for key in self.RUN_KEYS})
        out["saturation_by_actuator"] = dict(self.saturation_by_actuator)
        return out | dict(self.platform_summary)

    @classmethod
    def from_saved(cls, arrays: dict[str, np.ndarray], summary: dict[str, Any]) -> MujocoRecording | None:
        """Take a recording's arrays and keys out of a loaded run directory (``arrays``, ``summary``
        lose them); None, leaving both as they are, where the platform or an array is missing."""
        from mm_mujoco.sim.platforms import PLATFORMS

        name = summary.get("platform")
        platform = PLATFORMS.get(name) if name in PLATFORMS else None
        if platform is None or any(k not in arrays for k in (*cls.SAMPLE_ARRAYS, *platform.extra_arrays)):
            return None
        values: dict[str, Any] = {name: arrays.pop(name) for name in cls.SAMPLE_ARRAYS}
        values.update({key: summary.pop(key, None) for key in cls.RUN_KEYS})
        own = platform.recording_type(*(arrays.pop(name) for name in platform.extra_arrays))
        keys = {key: summary.pop(key) for key in platform.summary_keys if key in summary}
        return cls(platform=summary.pop("platform"), platform_arrays=own, platform_summary=keys, **values)
