"""The typed result of a fidelity comparison (:mod:`mm_mujoco.fidelity.measure` measures it): frozen
dataclasses whose ``to_json()`` is what ``fidelity.json`` holds, with NaN and ±inf as null.
The metric definitions are :mod:`mm_mujoco.fidelity.measure`'s module doc.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from mm_mujoco.runs.results import Run, finite_or_none


def _plain(value: Any) -> Any:
    """JSON values of a result: nested results through their to_json, NaN/inf as null."""
    if isinstance(value, _Result):
        return value.to_json()
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return finite_or_none(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


class _Result:
    """A frozen dataclass whose to_json() is its fields, in order, as JSON values."""

    def to_json(self) -> dict[str, Any]:
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self) if f.repr}  # type: ignore[arg-type]


@dataclass(frozen=True)
class Pair(_Result):
    """One value per run."""

    ode: Any
    mujoco: Any


@dataclass(frozen=True)
class EePlatform(_Result):
    """One value for the end-effector, one for the platform centre."""

    ee: Any
    platform: Any


@dataclass(frozen=True)
class OutcomeAgreement(_Result):
    ode: str
    mujoco: str
    agree: bool


@dataclass(frozen=True)
class Timing(_Result):
    t_final: Pair
    arrival_time: Pair
    arrival_time_ratio: float | None


@dataclass(frozen=True)
class ErrorStats(_Result):
    """RMS over time, max and end value of a time-aligned distance [m], over ``t_overlap`` [s]."""

    rms: float
    max: float
    end: float
    t_overlap: float


@dataclass(frozen=True)
class AngleError(_Result):
    rms: float
    max: float
    end: float


@dataclass(frozen=True)
class PathDistances(_Result):
    frechet: float
    hausdorff: float


@dataclass(frozen=True)
class PathStats(_Result):
    ee: PathDistances
    platform: PathDistances
    resample_spacing_m: EePlatform


@dataclass(frozen=True)
class Lag(_Result):
    median_s: float | None
    p90_abs_s: float | None
    off_path_median_m: float
    off_path_max_m: float
    off_path_max_t: float
    off_path_max_xy: tuple[float, float]


@dataclass(frozen=True)
class Lyapunov(_Result):
    initial: float | None
    final: float | None
    rise_time_fraction: float
    total_rise: float


@dataclass(frozen=True)
class Physics(_Result):
    lateral_slip_max: float | None
    lateral_slip_rms: float | None
    saturation_fraction: float | None
    saturation_by_actuator: Mapping[str, float] | None
    turn_limited_fraction: float | None
    contact_samples: int | None
    platform: str | None


@dataclass(frozen=True)
class Distribution(_Result):
    median: float | None
    p90: float | None
    max: float | None
    mean: float | None


@dataclass(frozen=True)
class Cause(_Result):
    """An indicator that crossed its threshold: its name, a score in [0, 1], a sentence."""

    cause: str
    score: float
    text: str


@dataclass(frozen=True)
class Indicators(_Result):
    """The cause indicators over a window (the union of ``spans``) of the MuJoCo run."""

    spans: Any  # [a, b], or a list of [a, b]
    where_text: str
    turn_fraction: float | None
    ode_turn_fraction: float | None
    standstill_fraction: float | None
    slip_max: float | None
    slip_fraction: float | None
    saturation_fraction: float | None
    saturated_actuators: Mapping[str, float]
    contact_samples: int | None


@dataclass(frozen=True)
class Origin(_Result):
    """A run of re-synchronisation points with large local model error."""

    t_start: float
    t_end: float
    points: int
    resync_ee_max: float
    indicators: Indicators
    causes: tuple[Cause, ...]

    def to_json(self) -> dict[str, Any]:
        head = {k: _plain(getattr(self, k)) for k in ("t_start", "t_end", "points", "resync_ee_max")}
        gap = {"off_path_median": None, "median_error": 0.0, "lag_median_s": None}
        return {**head, **gap, **self.indicators.to_json(), "causes": _plain(self.causes)}


@dataclass(frozen=True)
class Episode(_Result):
    """A large deviation: the interval, its peak, the build-up's indicators and causes."""

    t_start: float
    t_end: float
    t_peak: float
    peak_error: float
    median_error: float
    where: tuple[float, float]
    off_path_median: float | None
    lag_median_s: float | None
    indicators: Indicators
    resync_ee_max: float | None
    causes: tuple[Cause, ...]

    def to_json(self) -> dict[str, Any]:
        out = {f.name: _plain(getattr(self, f.name)) for f in fields(self)[:8]}
        return {
            **out,
            **self.indicators.to_json(),
            "resync_ee_max": _plain(self.resync_ee_max),
            "causes": _plain(self.causes),
        }


@dataclass(frozen=True)
class Resync(_Result):
    count: int
    horizon_s: float
    skipped_outside_domain: int
    solver_failures: int
    t: tuple[float, ...]
    ee_error: tuple[float | None, ...]
    platform_error: tuple[float | None, ...]
    heading_error: tuple[float | None, ...]
    stats: Mapping[str, Distribution]
    origins: tuple[Origin, ...] = ()


@dataclass(frozen=True)
class CauseTime(_Result):
    cause: str
    seconds: float


@dataclass(frozen=True)
class Judgement(_Result):
    """The verdicts of the comparison (module doc, **judgement**)."""

    space_time: str  # agree | time_lag | paths_differ
    accumulated: bool
    accumulated_ratio: float | None
    resync_above_large_t: tuple[float, ...]
    cause_tally: tuple[CauseTime, ...]
    carried_over: tuple[int, ...]


@dataclass(frozen=True)
class Series:
    """Per-sample curves the figures draw (not in fidelity.json)."""

    aligned_t: np.ndarray
    aligned_error: np.ndarray
    off_path_t: np.ndarray
    off_path: np.ndarray


@dataclass(frozen=True)
class PlatformFidelity(_Result):
    """Every fidelity metric of one MuJoCo run against the ODE run (module doc)."""

    outcome: OutcomeAgreement
    timing: Timing
    ee_error: ErrorStats
    platform_error: ErrorStats
    heading_error: AngleError
    path: PathStats
    lag: Lag
    final_position_difference: EePlatform
    lyapunov: Pair
    min_avoidance: Mapping[str, Pair]
    steering_beyond_fraction: Pair
    physics: Physics
    resync: Resync
    episodes: tuple[Episode, ...]
    episode_count: int
    judgement: Judgement
    series: Series = field(repr=False, compare=False, default=None)  # type: ignore[assignment]


@dataclass(frozen=True)
class RunBrief(_Result):
    backend: str
    outcome: str
    message: str
    t_final: float
    final_distance: float | None
    wall_time_s: float

    @classmethod
    def of(cls, run: Run) -> RunBrief:
        return cls(
            run.backend,
            str(run.outcome),
            run.message,
            run.t_final,
            finite_or_none(run.final_distance),
            float(run.wall_time_s),
        )


@dataclass(frozen=True)
class Fidelity(_Result):
    """The whole comparison: the scenario, the settings, the ODE run and one result per platform.

    ``to_json()`` is ``fidelity.json``: ``platforms[p]`` is ``{"dir", "run", **result}``.
    """

    scenario: Mapping[str, Any]
    settings: Mapping[str, Any]
    ode: RunBrief
    runs: Mapping[str, RunBrief]
    platforms: Mapping[str, PlatformFidelity]

    def to_json(self) -> dict[str, Any]:
        return {
            "scenario": _plain(self.scenario),
            "settings": _plain(self.settings),
            "ode": {"dir": "ode", **self.ode.to_json()},
            "platforms": {
                p: {"dir": f"mujoco_{p}", "run": self.runs[p].to_json(), **res.to_json()}
                for p, res in self.platforms.items()
            },
        }
