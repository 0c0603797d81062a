"""Physics fidelity: MuJoCo runs against the ideal model (system (2) under Theorem 1's controller).

:func:`compare` runs the ODE backend and the MuJoCo backend (per platform variant) from one resolved
scenario into run directories under ``out_dir`` (``ode/``, ``mujoco_<platform>/``), then writes
``fidelity.json``, ``fidelity.md`` and ``figures/``. :func:`compare_runs` compares two loaded runs;
:func:`recompare` redoes the comparison from run directories written earlier.

Metrics (the path metrics themselves are defined in :mod:`mm_mujoco.metrics`):

- **outcome**: both outcomes and whether they agree.
- **arrival time**: the first sample time the end-effector is inside the target disc (None if
  never); the ratio is MuJoCo / ODE. ``t_final`` is when each run ended (its outcome time).
- **ee_error / platform_error**: time-aligned distance between the end-effectors (platform
  centres p_0, eq. 3) over the overlap of the two runs: RMS, max and at the end of the overlap;
  **heading_error** the same for the wrapped difference of θ0 [rad].
- **path**: discrete Fréchet and Hausdorff distances between the end-effector paths and between the
  platform-centre paths, on arc-length resampled paths (spacing reported).
- **lag**: for every MuJoCo sample, the distance to the ODE end-effector path (off-path: to the
  polyline through its samples) and the time difference to the ODE's passage at the nearest
  point (lag > 0: MuJoCo behind; undefined while the MuJoCo end-effector is at rest); median lag,
  90th percentile of |lag|, median and max off-path distance with where and when the max is.
- **final_position_difference**: |end − end| of the end-effectors and of the platform centres,
  whatever the two end times.
- **lyapunov**: L at the start and end of each run, the fraction of time L increased between
  samples and the total increase (Theorem 1 forbids any in the ideal model).
- **min_avoidance**: the minimum over the run of each avoidance family W, EO, RO, S, U
  (> 0 is safe).
- **steering_beyond_fraction**: fraction of time the commanded platform speeds needed a steering
  angle beyond φ_max, |atan(ℓ0 ω0 / v0)| > φ_max, turning at v0 ≈ 0 counted as beyond
  (:func:`mm_mujoco.metrics.steering_beyond`). "Commanded" is (v0, ω0) = −G/δ at each sampled
  state, the speeds Theorem 1's controller drives towards (:func:`commanded_speeds`), for both runs.
- **physics** (MuJoCo only): max and RMS (over time) rear-axle lateral slip speed, fraction of time
  any actuator was saturated (and per actuator), the number of samples with robot–obstacle contact,
  and the backend's own fraction of physics steps in which the wheeled reference model clamped
  ω_ref to the turn limit.
- **resync**: the re-synchronised error. From K states x_mj(t_k) evenly spread along the MuJoCo run
  (t_k ≤ T − h), integrate the ideal model for h seconds with the same controller
  (:func:`mm_mujoco.ode.propagate`) and compare its end state with x_mj(t_k + h): end-effector,
  platform-centre and heading errors against t_k, and their distribution (median, 90th percentile,
  max). It measures the model error over a short horizon, free of the divergence accumulated
  before t_k. States outside the model's domain (some avoidance function ≤ 0, e.g. a speed beyond
  its bound) are skipped and counted; a failed solve is recorded as null and counted.
- **episodes**: large deviations, the intervals where the time-aligned end-effector error exceeds
  LARGE_ERROR (closer than MERGE_GAP merged; the MAX_EPISODES largest), each with the indicators
  measured over its build-up, from LOOKBACK seconds before the threshold crossing to the peak
  (steering beyond φ_max, standstill, slip, saturation per actuator, contact, re-synchronised
  error), the off-path distance against the lag over the whole interval, and the causes those
  numbers point to (:func:`_causes`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from . import metrics
from .controller import _control_kernel
from .errors import ConfigError
from .kinematics import body_centres
from .ode import propagate
from .plots import STYLE, TRANSIENT_S, describe_run, draw_workspace, save_figure
from .potentials import FAMILIES, family_minima_kernel_args, state_minima
from .provenance import provenance
from .results import Run, load_run, prepare_run_dir, write_json
from .scenario import Scenario

PLATFORMS = ("wheeled", "ideal")
RESYNC_COUNT = 50  # K
RESYNC_HORIZON = 0.5  # h [s]
LARGE_ERROR = 0.1  # [m] time-aligned end-effector error that makes a large deviation
MERGE_GAP = 1.0  # [s] large-deviation intervals closer than this are one episode
LOOKBACK = 2.0  # [s] before an episode's threshold crossing, searched for its cause
MAX_EPISODES = 6  # the largest episodes reported, by peak error
STANDSTILL_SPEED = 0.05  # [m/s] |v0| below this counts as v0 ≈ 0
SLIP_LIMIT = 0.05  # [m/s] lateral slip speed counted as slipping
CAUSE_FRACTION = 0.1  # an indicator active this share of an episode's window is named a cause
LAG_RATIO = 0.5  # off-path distance below this share of the aligned error: a time lag
ACCUMULATED_RATIO = 3.0  # aligned RMS over median resync error above this: divergence, not model
COLOURS = {"ode": "black", "wheeled": "tab:red", "ideal": "tab:blue"}


@dataclass(frozen=True)
class _Track:
    """The finite prefix of a run: times, states, end-effector, platform centre p_0, heading θ0."""

    t: np.ndarray
    state: np.ndarray
    ee: np.ndarray
    centre: np.ndarray
    heading: np.ndarray


def _track(run: Run) -> _Track:
    finite = np.all(np.isfinite(run.state), axis=1)
    count = int(np.argmin(finite)) if not finite.all() else finite.size
    count = max(count, 1)  # a run always has its initial state
    state = run.state[:count]
    return _Track(
        t=run.t[:count], state=state, ee=state[:, :2], centre=platform_centres(run.scenario, state),
        heading=np.unwrap(state[:, 2]),  # a backend may report θ0 wrapped to (−π, π]
    )  # fmt: skip


def platform_centres(scenario: Scenario, states: np.ndarray) -> np.ndarray:
    """(T, 2) platform centre p_0 (eq. 3) at each state."""
    n, lengths = scenario.n, scenario.lengths
    return np.array([body_centres(np.ascontiguousarray(s[: n + 3]), lengths)[0] for s in states])


def _num(value: Any) -> float | None:
    """A JSON-safe float: None for None, NaN and ±inf."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _nums(values: np.ndarray) -> list[float | None]:
    """A JSON-safe list: NaN (a failed solve) as None."""
    return [_num(v) for v in values]


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


# ---------------------------------------------------------------------------------------------
# comparison of two runs
# ---------------------------------------------------------------------------------------------


def compare_runs(
    ode_run: Run,
    mj_run: Run,
    *,
    resync_count: int = RESYNC_COUNT,
    resync_horizon: float = RESYNC_HORIZON,
    max_path_points: int = metrics.DEFAULT_MAX_POINTS,
) -> dict[str, Any]:
    """Every fidelity metric of ``mj_run`` against ``ode_run`` (module doc), JSON-ready.

    Both runs must come from the same scenario (the re-synchronisation integrates ``mj_run``'s).
    """
    ref, other = _track(ode_run), _track(mj_run)
    ee = metrics.aligned_error(ref.t, ref.ee, other.t, other.ee)
    ee_path = metrics.path_distances(ref.ee, other.ee, max_path_points)
    centre_path = metrics.path_distances(ref.centre, other.centre, max_path_points)
    off_path, lag = metrics.lag_along_path(ref.t, ref.ee, other.t, other.ee)
    resync = resynchronised_error(mj_run, resync_count, resync_horizon)
    signals = _signals(mj_run, other)
    ode_signals = _signals(ode_run, ref)
    result: dict[str, Any] = {
        "outcome": {
            "ode": ode_run.outcome,
            "mujoco": mj_run.outcome,
            "agree": ode_run.outcome == mj_run.outcome,
        },  # fmt: skip
        "timing": _timing(ode_run, ref, mj_run, other),
        "ee_error": _error_summary(ee),
        "platform_error": _error_summary(metrics.aligned_error(ref.t, ref.centre, other.t, other.centre)),
        "heading_error": _heading_error(ref, other),
        "path": {
            "ee": {"frechet": ee_path.frechet, "hausdorff": ee_path.hausdorff},
            "platform": {"frechet": centre_path.frechet, "hausdorff": centre_path.hausdorff},
            "resample_spacing_m": {"ee": ee_path.spacing, "platform": centre_path.spacing},
        },
        "lag": _lag_summary(off_path, lag, other),
        "final_position_difference": {
            "ee": float(np.linalg.norm(other.ee[-1] - ref.ee[-1])),
            "platform": float(np.linalg.norm(other.centre[-1] - ref.centre[-1])),
        },
        "lyapunov": {"ode": _lyapunov_summary(ode_run), "mujoco": _lyapunov_summary(mj_run)},
        "min_avoidance": {
            f: {
                "ode": _num(np.min(ode_run.minima[:, i])),
                "mujoco": _num(np.min(mj_run.minima[:, i])),
            }
            for i, f in enumerate(FAMILIES)
        },
        "steering_beyond_fraction": {
            "ode": metrics.time_fraction(ref.t, ode_signals["turn"]),
            "mujoco": metrics.time_fraction(other.t, signals["turn"]),
        },
        "physics": _physics_summary(mj_run, other, signals),
        "resync": resync,
    }
    result["episodes"], result["episode_count"] = _episodes(
        ee, ref, other, off_path, lag, signals, ode_signals["turn"], resync
    )
    resync["origins"] = _model_error_origins(ref, other, signals, ode_signals["turn"], resync)
    return result


def _timing(ode_run: Run, ref: _Track, mj_run: Run, other: _Track) -> dict[str, Any]:
    sc = ode_run.scenario
    arrive = [metrics.first_entry_time(tr.t, tr.ee, sc.target_center, sc.target_radius)
              for tr in (ref, other)]  # fmt: skip
    ratio = arrive[1] / arrive[0] if None not in arrive and arrive[0] > 0 else None
    return {
        "t_final": {"ode": ode_run.t_final, "mujoco": mj_run.t_final},
        "arrival_time": {"ode": arrive[0], "mujoco": arrive[1]},
        "arrival_time_ratio": ratio,
    }


def _error_summary(err: metrics.AlignedError) -> dict[str, float]:
    return {"rms": err.rms, "max": err.max, "end": err.end, "t_overlap": err.t_overlap}


def _heading_error(ref: _Track, other: _Track) -> dict[str, float]:
    grid = metrics.common_grid(ref.t, other.t)
    diff = np.abs(_wrap(np.interp(grid, ref.t, ref.heading) - np.interp(grid, other.t, other.heading)))
    return {"rms": metrics.time_rms(grid, diff), "max": float(diff.max()), "end": float(diff[-1])}


def _lag_summary(off_path: np.ndarray, lag: np.ndarray, other: _Track) -> dict[str, Any]:
    moving = lag[np.isfinite(lag)]
    worst = int(np.argmax(off_path))
    return {
        "median_s": _median(moving),
        "p90_abs_s": float(np.percentile(np.abs(moving), 90)) if moving.size else None,
        "off_path_median_m": float(np.median(off_path)),
        "off_path_max_m": float(off_path[worst]),
        "off_path_max_t": float(other.t[worst]),
        "off_path_max_xy": other.ee[worst].tolist(),
    }


def _lyapunov_summary(run: Run) -> dict[str, float | None]:
    t, lyap = run.t, run.L
    finite = np.isfinite(lyap)
    t, lyap = t[finite], lyap[finite]
    if lyap.size < 2 or t[-1] <= t[0]:
        return {"initial": _num(lyap[0]) if lyap.size else None,
                "final": _num(lyap[-1]) if lyap.size else None,
                "rise_time_fraction": 0.0, "total_rise": 0.0}  # fmt: skip
    step = np.diff(lyap)
    rising = step > 1e-12 * np.maximum(np.abs(lyap[:-1]), 1.0)
    return {
        "initial": float(lyap[0]),
        "final": float(lyap[-1]),
        "rise_time_fraction": float(np.sum(np.diff(t)[rising]) / (t[-1] - t[0])),
        "total_rise": float(np.sum(step[rising])),
    }


# ---------------------------------------------------------------------------------------------
# MuJoCo indicators: steering demand, slip, saturation, contact
# ---------------------------------------------------------------------------------------------


def commanded_speeds(scenario: Scenario, states: np.ndarray) -> np.ndarray:
    """(T, 2) the platform speeds (v0, ω0) the controller drives towards at each state, −G/δ.

    ν̇ = −(δ∘ν + G)/g (Theorem 1) relaxes ν to −G/δ; the wheeled backend's reference model
    filters towards the same value before clamping ω_ref to the turn limit, so this is the
    commanded yaw rate the steering would have to realise.
    """
    params = scenario.params
    out = np.empty((states.shape[0], 2))
    for i, state in enumerate(states):
        out[i] = -_control_kernel(state, *params)[1][:2] / params.delta[:2]
    return out


def _extra(run: Run, name: str, count: int) -> np.ndarray | None:
    values = run.extra_arrays.get(name)
    return None if values is None else np.asarray(values)[:count]


def _signals(run: Run, track: _Track) -> dict[str, Any]:
    """Per-sample indicators on the run's samples (None where the backend does not record one)."""
    sc, count = run.scenario, track.t.size
    commanded = commanded_speeds(sc, track.state)
    slip = _extra(run, "lateral_slip", count)
    saturated = _extra(run, "saturated", count)
    contacts = _extra(run, "contacts", count)
    by_actuator = None if saturated is None else saturated.reshape(count, -1).astype(bool)
    return {
        "turn": metrics.steering_beyond(commanded[:, 0], commanded[:, 1], sc.platform_length, sc.phi_max),
        "standstill": np.abs(track.state[:, sc.n + 3]) < STANDSTILL_SPEED,
        "slip": None if slip is None else np.abs(slip.astype(float)),
        "saturated_by": by_actuator,
        "saturated": None if by_actuator is None else by_actuator.any(axis=1),
        "actuators": _actuator_names(run, None if by_actuator is None else by_actuator.shape[1]),
        "contact": None if contacts is None else contacts.astype(float) > 0,
    }


def _actuator_names(run: Run, count: int | None) -> list[str]:
    """Actuator names in index order (from the backend's per-actuator saturation summary)."""
    names = list(run.extra_summary.get("saturation_by_actuator") or {})
    if count is None:
        return []
    return names if len(names) == count else [f"actuator {a}" for a in range(count)]


def _physics_summary(run: Run, track: _Track, signals: Mapping[str, Any]) -> dict[str, Any]:
    """Slip, saturation and contact of a MuJoCo run; the backend's per-physics-step counts
    (``turn_limited_fraction``: the wheeled reference model clamped ω_ref) passed through."""
    t = track.t
    slip, sat, contact = signals["slip"], signals["saturated"], signals["contact"]
    extra = run.extra_summary
    return {
        "lateral_slip_max": None if slip is None else float(slip.max()),
        "lateral_slip_rms": None if slip is None else metrics.time_rms(t, slip),
        "saturation_fraction": None if sat is None else metrics.time_fraction(t, sat),
        "saturation_by_actuator": (None if sat is None else {
            name: metrics.time_fraction(t, signals["saturated_by"][:, a])
            for a, name in enumerate(signals["actuators"])}),
        "turn_limited_fraction": _num(extra.get("turn_limited_fraction")),
        "contact_samples": None if contact is None else int(np.count_nonzero(contact)),
        "platform": extra.get("platform"),
    }  # fmt: skip


# ---------------------------------------------------------------------------------------------
# re-synchronised error
# ---------------------------------------------------------------------------------------------


def resynchronised_error(
    run: Run, count: int = RESYNC_COUNT, horizon: float = RESYNC_HORIZON
) -> dict[str, Any]:
    """Model error over ``horizon`` seconds from ``count`` states along ``run`` (module doc)."""
    track = _track(run)
    scenario = run.scenario
    usable = np.count_nonzero(track.t <= track.t[-1] - horizon + 1e-9)
    picks = np.unique(np.linspace(0, usable - 1, count).round().astype(int)) if usable and count else []
    avoid_args = family_minima_kernel_args(scenario.params)
    times, errors, skipped = [], [], 0
    for i in picks:
        start = track.state[i]
        if np.any(state_minima(avoid_args, start) <= 0):
            skipped += 1
            continue
        predicted = propagate(scenario, start, horizon)
        actual = metrics.interpolate(track.t, track.state, np.array([track.t[i] + horizon]))[0]
        errors.append(_state_errors(scenario, predicted, actual))
        times.append(float(track.t[i]))
    errs = np.array(errors).reshape(-1, 3)
    return {
        "count": len(times), "horizon_s": horizon, "skipped_outside_domain": skipped,
        "solver_failures": int(np.count_nonzero(~np.isfinite(errs[:, 0]))), "t": times,
        "ee_error": _nums(errs[:, 0]), "platform_error": _nums(errs[:, 1]),
        "heading_error": _nums(errs[:, 2]),
        "stats": {name: _distribution(errs[:, j])
                  for j, name in enumerate(("ee", "platform", "heading"))},
    }  # fmt: skip


def _state_errors(scenario: Scenario, predicted: np.ndarray, actual: np.ndarray) -> list[float]:
    """End-effector [m], platform-centre [m] and heading [rad] error (NaN if the solver failed)."""
    if not np.all(np.isfinite(predicted)):
        return [math.nan] * 3
    centres = platform_centres(scenario, np.stack([predicted, actual]))
    return [
        float(np.linalg.norm(predicted[:2] - actual[:2])),
        float(np.linalg.norm(centres[0] - centres[1])),
        float(abs(_wrap(predicted[2] - actual[2]))),
    ]


def _distribution(values: np.ndarray) -> dict[str, float | None]:
    values = values[np.isfinite(values)]
    if not values.size:
        return {"median": None, "p90": None, "max": None, "mean": None}
    return {"median": float(np.median(values)), "p90": float(np.percentile(values, 90)),
            "max": float(values.max()), "mean": float(values.mean())}  # fmt: skip


# ---------------------------------------------------------------------------------------------
# large deviations and their causes
# ---------------------------------------------------------------------------------------------


def _episodes(
    ee: metrics.AlignedError, ref: _Track, other: _Track, off_path: np.ndarray, lag: np.ndarray,
    signals: Mapping[str, Any], ode_turn: np.ndarray, resync: Mapping[str, Any],
) -> tuple[list[dict[str, Any]], int]:  # fmt: skip
    """The MAX_EPISODES largest intervals where the aligned ee error exceeds LARGE_ERROR, with
    their causes, and how many such intervals there are in all."""
    spans = _merge(metrics.intervals(ee.error > LARGE_ERROR), ee.t, MERGE_GAP)
    spans = sorted(spans, key=lambda s: -ee.error[s[0] : s[1]].max())
    total, spans = len(spans), spans[:MAX_EPISODES]
    out = []
    for i0, i1 in sorted(spans):
        start, end = float(ee.t[i0]), float(ee.t[i1 - 1])
        peak = i0 + int(np.argmax(ee.error[i0:i1]))
        t_peak = float(ee.t[peak])
        # the build-up: from LOOKBACK before the threshold crossing to the peak
        build = (max(start - LOOKBACK, float(ee.t[0])), t_peak)
        inside = (other.t >= start) & (other.t <= end)
        stats = {
            "t_start": start, "t_end": end, "t_peak": t_peak,
            "peak_error": float(ee.error[peak]), "median_error": float(np.median(ee.error[i0:i1])),
            "where": metrics.interpolate(other.t, other.ee, ee.t[peak : peak + 1])[0].tolist(),
            "off_path_median": _median(off_path[inside]), "lag_median_s": _median(lag[inside]),
            **_window_stats(ref, other, signals, ode_turn, [build],
                            f"the build-up t = {build[0]:.1f}–{build[1]:.1f} s"),
            "resync_ee_max": _resync_max(resync, *build),
        }  # fmt: skip
        stats["causes"] = _causes(stats)
        out.append(stats)
    return out, total


def _model_error_origins(
    ref: _Track, other: _Track, signals: Mapping[str, Any], ode_turn: np.ndarray,
    resync: Mapping[str, Any],
) -> list[dict[str, Any]]:  # fmt: skip
    """Where the local model error is large: runs of consecutive re-synchronisation points whose
    end-effector error exceeds LARGE_ERROR, with the indicators over their windows [t_k, t_k + h]
    (the time between two points is not looked at: nothing is known there)."""
    h = resync["horizon_s"]
    above = [e is not None and e > LARGE_ERROR for e in resync["ee_error"]]
    out = []
    for i0, i1 in metrics.intervals(above):
        starts = resync["t"][i0:i1]
        spans = [(t, t + h) for t in starts]
        where = (
            f"t = {starts[0]:.1f}–{starts[0] + h:.1f} s"
            if len(starts) == 1
            else f"the {len(starts)} windows of {h:g} s from t = {starts[0]:.1f} to {starts[-1]:.1f} s"
        )
        stats = {"t_start": starts[0], "t_end": starts[-1] + h, "points": len(starts),
                 "resync_ee_max": max(resync["ee_error"][i0:i1]), "off_path_median": None,
                 "median_error": 0.0, "lag_median_s": None,
                 **_window_stats(ref, other, signals, ode_turn, spans, where)}  # fmt: skip
        stats["causes"] = _causes(stats)
        out.append(stats)
    return out


def _window_stats(
    ref: _Track, other: _Track, signals: Mapping[str, Any], ode_turn: np.ndarray,
    spans: Sequence[tuple[float, float]], where: str,
) -> dict[str, Any]:  # fmt: skip
    """The cause indicators over the union of time spans [a, b] of the MuJoCo run (and the ODE's
    turn demand over the same spans); ``where`` names the spans in sentences."""
    window = _in_spans(other.t, spans)
    ode_window = _in_spans(ref.t, spans)
    contact = signals["contact"]
    return {
        "spans": [list(span) for span in spans] if len(spans) > 1 else list(spans[0]),
        "where_text": where,
        "turn_fraction": _share(other.t, signals["turn"], window),
        "ode_turn_fraction": _share(ref.t, ode_turn, ode_window),
        "standstill_fraction": _share(other.t, signals["standstill"], window),
        "slip_max": _peak(signals["slip"], window),
        "slip_fraction": _share(other.t, _above(signals["slip"], SLIP_LIMIT), window),
        "saturation_fraction": _share(other.t, signals["saturated"], window),
        "saturated_actuators": _saturated_actuators(other.t, signals, window),
        "contact_samples": None if contact is None else int(np.count_nonzero(contact[window])),
    }


def _in_spans(t: np.ndarray, spans: Sequence[tuple[float, float]]) -> np.ndarray:
    mask = np.zeros(t.size, dtype=bool)
    for a, b in spans:
        mask |= (t >= a) & (t <= b)
    return mask


def _merge(spans: Sequence[tuple[int, int]], t: np.ndarray, gap: float) -> list[tuple[int, int]]:
    merged: list[tuple[int, int]] = []
    for a, b in spans:
        if merged and t[a] - t[merged[-1][1] - 1] < gap:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    return merged


def _saturated_actuators(t: np.ndarray, signals: Mapping[str, Any], window: np.ndarray) -> dict:
    """Actuators saturated at least CAUSE_FRACTION of the window, with their time fractions."""
    by = signals["saturated_by"]
    if by is None or not window.any():
        return {}
    shares = {name: _share(t, by[:, a], window) or 0.0
              for a, name in enumerate(signals["actuators"])}  # fmt: skip
    return {k: v for k, v in sorted(shares.items(), key=lambda kv: -kv[1]) if v >= CAUSE_FRACTION}


def _median(values: np.ndarray) -> float | None:
    """Median of the finite values, None if there are none."""
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else None


def _share(t: np.ndarray, mask: np.ndarray | None, window: np.ndarray) -> float | None:
    """Time fraction of ``window`` (a sample mask, maybe several spans) during which ``mask``
    holds, with each sample weighted by the time it spans in the whole run."""
    if mask is None or not window.any():
        return None
    w = metrics.time_weights(t) * window
    return float(np.sum(w * np.asarray(mask, dtype=bool)) / np.sum(w)) if np.sum(w) > 0 else None


def _peak(values: np.ndarray | None, window: np.ndarray) -> float | None:
    return None if values is None or not window.any() else float(values[window].max())


def _above(values: np.ndarray | None, limit: float) -> np.ndarray | None:
    return None if values is None else values > limit


def _resync_max(resync: Mapping[str, Any], start: float, end: float) -> float | None:
    picked = [e for t, e in zip(resync["t"], resync["ee_error"], strict=True)
              if start <= t <= end and e is not None]  # fmt: skip
    return max(picked) if picked else None


def _causes(s: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The indicators of one episode that cross their thresholds, strongest first.

    The window is an episode's build-up or a model-error origin's re-synchronisation windows.
    turn limit: the commanded speeds (MuJoCo's or the ODE's) needed steering beyond φ_max for at
    least CAUSE_FRACTION of the window; slip: |lateral slip| > SLIP_LIMIT for that share;
    saturation: any actuator saturated for that share; contact: any robot contact; time lag: over
    the interval the median off-path distance is below LAG_RATIO × the median aligned error.
    Each cause has a name, a score in [0, 1] (the share of the window it was active, for the
    time lag 1 − off-path/aligned error) and a sentence built from the measured numbers.
    """
    window = s["where_text"]
    found = []
    turn = max(s["turn_fraction"] or 0.0, s["ode_turn_fraction"] or 0.0)
    if turn >= CAUSE_FRACTION:
        found.append(("turn limit", turn, (
            f"the commanded yaw rate needed steering beyond φ_max for {_pct(s['turn_fraction'])} "
            f"of {window}{_ode_turn_note(s['ode_turn_fraction'])}, with "
            f"v0 ≈ 0 for {_pct(s['standstill_fraction'])}")))  # fmt: skip
    if (s["slip_fraction"] or 0.0) >= CAUSE_FRACTION:
        found.append(("slip", s["slip_fraction"], (
            f"lateral slip above {SLIP_LIMIT:g} m/s for {_pct(s['slip_fraction'])} of {window}, "
            f"up to {s['slip_max']:.2f} m/s")))  # fmt: skip
    if (s["saturation_fraction"] or 0.0) >= CAUSE_FRACTION:
        found.append(
            (
                "saturation",
                s["saturation_fraction"],
                f"an actuator saturated for {_pct(s['saturation_fraction'])} of {window}"
                + _actuator_list(s["saturated_actuators"]),
            )
        )
    if s["contact_samples"]:
        found.append(("contact", 1.0, f"contact with an obstacle in {s['contact_samples']} samples"))
    off, err = s["off_path_median"], s["median_error"]
    lag = s["lag_median_s"]
    if off is not None and lag is not None and err > 0 and off < LAG_RATIO * err:
        found.append(("time lag", 1.0 - off / err, (
            f"the MuJoCo end-effector stays {_f(off)} m (median) from the ODE path while the "
            f"time-aligned error is {err:.2f} m: it runs {abs(lag):.2f} s "
            f"{'behind' if lag > 0 else 'ahead of'} the ODE")))  # fmt: skip
    found.sort(key=lambda c: -c[1])
    return [{"cause": name, "score": float(score), "text": text} for name, score, text in found]


def _ode_turn_note(fraction: float | None) -> str:
    """The ODE's own turn demand over the same time, when the ODE run covers it."""
    return "" if fraction is None else f" (the ODE model's for {_pct(fraction)})"


def _actuator_list(shares: Mapping[str, float]) -> str:
    if not shares:
        return ""
    return " (" + ", ".join(f"{name} {_pct(v)}" for name, v in shares.items()) + ")"


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.0f} %"


# ---------------------------------------------------------------------------------------------
# orchestration and files
# ---------------------------------------------------------------------------------------------


def check_platforms(platforms: Sequence[str]) -> tuple[str, ...]:
    """The platform variants to compare; a ConfigError naming ``platform`` if one is unknown."""
    chosen = tuple(platforms)
    bad = [p for p in chosen if p not in PLATFORMS]
    if bad or not chosen:
        raise ConfigError(f"platform: {bad[0] if bad else 'none'!r} is not one of {', '.join(PLATFORMS)}")
    return tuple(dict.fromkeys(chosen))


def compare(
    scenario: Scenario,
    out_dir: str | Path,
    *,
    platforms: Sequence[str] = ("wheeled",),
    progress: Callable[[float], None] | None = None,
    resync_count: int = RESYNC_COUNT,
    resync_horizon: float = RESYNC_HORIZON,
    run_figures: bool = False,
) -> dict[str, Any]:
    """Run the ODE and MuJoCo (each platform) backends from ``scenario`` and compare them.

    Writes ``out_dir/scenario.yaml``, the run directories ``ode/`` and ``mujoco_<platform>/``
    (with their own figures when ``run_figures``), then ``fidelity.json``, ``fidelity.md`` and
    ``figures/``. Returns the ``fidelity.json`` data.
    """
    from .api import execute

    chosen = check_platforms(platforms)
    out = prepare_run_dir(out_dir, scenario)
    ode_run = execute(scenario, out / "ode", backend="ode", figures=run_figures, progress=progress)
    mj_runs = {
        p: execute(scenario, out / f"mujoco_{p}", backend="mujoco", platform=p,
                   figures=run_figures, progress=progress)
        for p in chosen
    }  # fmt: skip
    return write_comparison(ode_run, mj_runs, out, resync_count=resync_count,
                            resync_horizon=resync_horizon)  # fmt: skip


def recompare(out_dir: str | Path, **options: Any) -> dict[str, Any]:
    """Redo the comparison from the run directories a :func:`compare` call left in ``out_dir``."""
    out = Path(out_dir)
    mj_runs = {p: load_run(out / f"mujoco_{p}") for p in PLATFORMS if (out / f"mujoco_{p}").is_dir()}
    return write_comparison(load_run(out / "ode"), mj_runs, out, **options)


def write_comparison(
    ode_run: Run, mj_runs: Mapping[str, Run], out_dir: str | Path, **options: Any
) -> dict[str, Any]:
    """Compare each MuJoCo run with the ODE run; write fidelity.json, fidelity.md, figures/."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = {p: compare_runs(ode_run, run, **options) for p, run in mj_runs.items()}
    sc = ode_run.scenario
    data = {
        "scenario": {"n_links": sc.n, "random_seed": sc.random_seed,
                     "target_center": sc.target_center.tolist(), "target_radius": sc.target_radius},
        "settings": {"resync_count": options.get("resync_count", RESYNC_COUNT),
                     "resync_horizon_s": options.get("resync_horizon", RESYNC_HORIZON),
                     "large_error_m": LARGE_ERROR, "lookback_s": LOOKBACK,
                     "slip_limit_m_s": SLIP_LIMIT, "standstill_speed_m_s": STANDSTILL_SPEED},
        "ode": {"dir": "ode", **_brief(ode_run)},
        "platforms": {p: {"dir": f"mujoco_{p}", "run": _brief(mj_runs[p]), **results[p]}
                      for p in results},
        "provenance": provenance(),
    }  # fmt: skip
    write_json(out / "fidelity.json", data)
    figures = fidelity_figures(ode_run, mj_runs, results, out / "figures")
    (out / "fidelity.md").write_text(fidelity_markdown(data, [f.relative_to(out) for f in figures]))
    return data


def _brief(run: Run) -> dict[str, Any]:
    return {"backend": run.backend, "outcome": run.outcome, "message": run.message,
            "t_final": run.t_final, "final_distance": _num(run.final_distance),
            "wall_time_s": float(run.wall_time_s)}  # fmt: skip


# ---------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------

FIGURES = ("paths.png", "errors.png", "lyapunov.png", "speeds_controls.png")


def fidelity_figures(
    ode_run: Run, mj_runs: Mapping[str, Run], results: Mapping[str, Any], out_dir: str | Path
) -> list[Path]:
    """Write the comparison figures (FIGURES) into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    builders = (paths_figure, errors_figure, lyapunov_figure, speeds_controls_figure)
    with matplotlib.rc_context(STYLE):
        return [save_figure(build(ode_run, mj_runs, results), out / name)
                for name, build in zip(FIGURES, builders, strict=True)]  # fmt: skip


def _runs(ode_run: Run, mj_runs: Mapping[str, Run]) -> list[tuple[str, str, Run]]:
    """(key, legend label, run) for the ODE run and each MuJoCo platform run."""
    return [("ode", "ODE (ideal model)", ode_run)] + [(p, f"MuJoCo {p}", run) for p, run in mj_runs.items()]


def paths_figure(ode_run: Run, mj_runs: Mapping[str, Run], results: Mapping[str, Any]) -> Figure:
    """End-effector (solid) and platform-centre (dashed) paths of every run over the workspace,
    each large-deviation episode's peak marked; on the right a zoom on the point where a MuJoCo
    end-effector path is furthest from the ODE path."""
    fig = Figure(figsize=(12.0, 7.4), layout="constrained")
    whole, zoom = fig.subplots(1, 2, width_ratios=[1.6, 1])
    for ax in (whole, zoom):
        draw_workspace(ax, ode_run.scenario)
        _draw_paths(ax, ode_run, mj_runs, results)
    if results:
        key = max(results, key=lambda p: results[p]["lag"]["off_path_max_m"])
        lag = results[key]["lag"]
        half = max(1.5, 4.0 * lag["off_path_max_m"])
        (x, y) = lag["off_path_max_xy"]
        zoom.set_xlim(x - half, x + half)
        zoom.set_ylim(y - half, y + half)
        zoom.set_title(f"zoom: {key} furthest from the ODE path,\n{lag['off_path_max_m']:.3f} m at "
                       f"t = {lag['off_path_max_t']:.1f} s")  # fmt: skip
    fig.suptitle("End-effector (solid) and platform-centre (dashed) paths; "
                 "circles: peaks of large deviations (numbered as in fidelity.md)")  # fmt: skip
    whole.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=2, frameon=False)
    return fig


def _draw_paths(ax: Axes, ode_run: Run, mj_runs: Mapping[str, Run], results: Mapping[str, Any]) -> None:
    """The MuJoCo paths wide and translucent under the thin ODE path, so both stay visible."""
    for key, label, run in reversed(_runs(ode_run, mj_runs)):
        tr = _track(run)
        colour = COLOURS.get(key, "tab:green")
        lw, alpha = (1.0, 1.0) if key == "ode" else (2.4, 0.6)
        ax.plot(tr.ee[:, 0], tr.ee[:, 1], "-", color=colour, lw=lw, alpha=alpha, zorder=4,
                label=f"{label}: end-effector")  # fmt: skip
        ax.plot(tr.centre[:, 0], tr.centre[:, 1], "--", color=colour, lw=0.8 * lw, alpha=alpha,
                zorder=4)  # fmt: skip
        for j, ep in enumerate(results.get(key, {}).get("episodes", []), start=1):
            ax.plot(*ep["where"], "o", mfc="none", mec=colour, ms=9, zorder=6)
            ax.annotate(f"{key[0]}{j}", ep["where"], xytext=(5, 5), textcoords="offset points",
                        color=colour, fontsize=8, zorder=7)  # fmt: skip
    ax.plot(*ode_run.state[0, :2], "s", color="black", ms=6, zorder=8, label="start")


def errors_figure(ode_run: Run, mj_runs: Mapping[str, Run], results: Mapping[str, Any]) -> Figure:
    """Top: time-aligned end-effector error and off-path distance against t, re-synchronised
    errors as markers. Bottom: the distribution of the re-synchronised end-effector error."""
    fig = Figure(figsize=(8.0, 7.0), layout="constrained")
    top, bottom = fig.subplots(2, 1)
    ref = _track(ode_run)
    floor = 1e-6  # log axes: exact agreement is drawn at the floor
    for p, run in mj_runs.items():
        other, colour, res = _track(run), COLOURS.get(p, "tab:green"), results[p]["resync"]
        err = metrics.aligned_error(ref.t, ref.ee, other.t, other.ee)
        off, _ = metrics.lag_along_path(ref.t, ref.ee, other.t, other.ee)
        top.plot(err.t, np.maximum(err.error, floor), "-", color=colour, lw=1.1,
                 label=f"{p}: time-aligned error")  # fmt: skip
        top.plot(other.t, np.maximum(off, floor), ":", color=colour, lw=1.0,
                 label=f"{p}: distance to the ODE path")  # fmt: skip
        values = np.maximum(np.asarray(res["ee_error"], dtype=float), floor)
        top.plot(res["t"], values, "o", color=colour, ms=3.5, mfc="none",
                 label=f"{p}: re-synchronised error (h = {res['horizon_s']:g} s)")  # fmt: skip
        finite = values[np.isfinite(values)]
        if finite.size:
            bins = np.geomspace(max(finite.min(), floor), max(finite.max(), floor * 10), 25)
            bottom.hist(finite, bins=bins, color=colour, alpha=0.55, label=p)
    top.axhline(LARGE_ERROR, color="0.4", lw=0.7, ls="--", label=f"large deviation ({LARGE_ERROR:g} m)")
    top.set_yscale("log")
    top.set_xlabel("t [s]")
    top.set_ylabel("end-effector error [m]")
    top.set_title("MuJoCo against the ODE model: end-effector error")
    top.legend(loc="best", ncol=2, fontsize=7)
    bottom.set_xscale("log")
    bottom.set_xlabel("re-synchronised end-effector error [m]")
    bottom.set_ylabel("count")
    bottom.legend(loc="upper right")
    return fig


def lyapunov_figure(ode_run: Run, mj_runs: Mapping[str, Run], results: Mapping[str, Any]) -> Figure:
    """L(t) of every run (log axis); Theorem 1 makes the ODE's non-increasing."""
    fig = Figure(figsize=(7.5, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for key, label, run in _runs(ode_run, mj_runs):
        ax.plot(run.t, run.L, color=COLOURS.get(key, "tab:green"), lw=1.1, label=label)
    if all(np.any(np.isfinite(run.L) & (run.L > 0)) for _, _, run in _runs(ode_run, mj_runs)):
        ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("L [m²]")
    ax.set_title("Lyapunov function along each run")
    ax.legend(loc="upper right")
    return fig


def speeds_controls_figure(ode_run: Run, mj_runs: Mapping[str, Run], results: Mapping[str, Any]) -> Figure:
    """v0, ω0 and the controls u1..u_{n+2} of every run overlaid; control axes are clipped to
    the range after the first TRANSIENT_S seconds (the δ = 500 start dwarfs the rest)."""
    n = ode_run.scenario.n
    rows = [("$v_0$ [m/s]", lambda r: r.state[:, n + 3], False),
            (r"$\omega_0$ [rad/s]", lambda r: r.state[:, n + 4], False),
            (r"$u_1 = \dot v_0$ [m/s²]", lambda r: r.u[:, 0], True),
            (r"$u_2 = \dot\omega_0$ [rad/s²]", lambda r: r.u[:, 1], True)]  # fmt: skip
    rows += [(rf"$u_{{{k + 2}}} = \dot\omega_{{{k}}}$ [rad/s²]",
              lambda r, k=k: r.u[:, k + 1], True) for k in range(1, n + 1)]  # fmt: skip
    fig = Figure(figsize=(8.0, 1.7 * len(rows) + 1.0), layout="constrained")
    axes = fig.subplots(len(rows), 1, sharex=True)
    for ax, (ylabel, pick, clip) in zip(axes, rows, strict=True):
        later = []
        for key, label, run in _runs(ode_run, mj_runs):
            values = pick(run)
            ax.plot(run.t, values, color=COLOURS.get(key, "tab:green"), lw=0.9, label=label)
            later.append(values[(run.t >= TRANSIENT_S) & np.isfinite(values)])
        _clip_axis(ax, np.concatenate(later), clip)
        ax.set_ylabel(ylabel)
    axes[0].legend(loc="upper right", ncol=len(mj_runs) + 1)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Speeds and controls: " + "; ".join(
        describe_run(run) for _, _, run in _runs(ode_run, mj_runs)))  # fmt: skip
    return fig


def _clip_axis(ax: Axes, later: np.ndarray, clip: bool) -> None:
    if not clip or not later.size:
        return
    lo, hi = float(later.min()), float(later.max())
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
    ax.set_ylim(lo - pad, hi + pad)
    ax.text(0.005, 0.96, f"y clipped to t ≥ {TRANSIENT_S:g} s", transform=ax.transAxes,
            va="top", fontsize=7, color="0.35")  # fmt: skip


# ---------------------------------------------------------------------------------------------
# fidelity.md
# ---------------------------------------------------------------------------------------------


def fidelity_markdown(data: Mapping[str, Any], figures: Sequence[Path]) -> str:
    """The short report: a metric table per platform, then each platform's large deviations
    with the causes their numbers point to, then the figures."""
    ode = data["ode"]
    sc = data["scenario"]
    lines = [
        "# Physics fidelity: MuJoCo against the ideal ODE model", "",
        f"Scenario: n = {sc['n_links']}, obstacle seed {sc['random_seed']}, target "
        f"{_xy(sc['target_center'])} (radius {sc['target_radius']:g} m). "
        f"ODE: {ode['outcome']} at t = {ode['t_final']:.2f} s ({ode['message']}).", "",
        _metric_table(data["platforms"]), "",
    ]  # fmt: skip
    for platform, res in data["platforms"].items():
        lines += _platform_section(platform, res, data["settings"]) + [""]
    lines += ["## Figures", ""] + [f"- `{f}`" for f in figures] + [""]
    lines += ["Metric definitions: `mm_mujoco/compare.py` and `mm_mujoco/metrics.py` "
              "(module docstrings); raw numbers in `fidelity.json`."]  # fmt: skip
    return "\n".join(lines) + "\n"


def _xy(v: Sequence[float]) -> str:
    return f"({v[0]:.2f}, {v[1]:.2f})"


def _f(value: Any, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}g}"


_TABLE_ROWS: tuple[tuple[str, Callable[[Mapping[str, Any]], str]], ...] = (
    ("outcome (MuJoCo / agrees)", lambda r: f"{r['outcome']['mujoco']} / "
     f"{'yes' if r['outcome']['agree'] else 'no'}"),
    ("arrival time ODE / MuJoCo [s]", lambda r: f"{_f(r['timing']['arrival_time']['ode'], 4)} / "
     f"{_f(r['timing']['arrival_time']['mujoco'], 4)}"),
    ("arrival-time ratio", lambda r: _f(r["timing"]["arrival_time_ratio"], 4)),
    ("ee error RMS / max / end [m]", lambda r: " / ".join(
        _f(r["ee_error"][k]) for k in ("rms", "max", "end"))),
    ("overlap compared [s]", lambda r: _f(r["ee_error"]["t_overlap"], 4)),
    ("platform error RMS / max [m]", lambda r: f"{_f(r['platform_error']['rms'])} / "
     f"{_f(r['platform_error']['max'])}"),
    ("heading error RMS / max [rad]", lambda r: f"{_f(r['heading_error']['rms'])} / "
     f"{_f(r['heading_error']['max'])}"),
    ("ee path Fréchet / Hausdorff [m]", lambda r: f"{_f(r['path']['ee']['frechet'])} / "
     f"{_f(r['path']['ee']['hausdorff'])}"),
    ("platform path Fréchet / Hausdorff [m]", lambda r: f"{_f(r['path']['platform']['frechet'])}"
     f" / {_f(r['path']['platform']['hausdorff'])}"),
    ("final-position difference ee / platform [m]", lambda r: " / ".join(
        _f(r["final_position_difference"][k]) for k in ("ee", "platform"))),
    ("lag along the path, median [s]", lambda r: _f(r["lag"]["median_s"])),
    ("distance to the ODE path median / max [m]", lambda r: f"{_f(r['lag']['off_path_median_m'])}"
     f" / {_f(r['lag']['off_path_max_m'])}"),
    ("re-synchronised ee error median / p90 / max [m]", lambda r: " / ".join(
        _f(r["resync"]["stats"]["ee"][k]) for k in ("median", "p90", "max"))),
    ("L initial / final, ODE", lambda r: f"{_f(r['lyapunov']['ode']['initial'])} / "
     f"{_f(r['lyapunov']['ode']['final'])}"),
    ("L initial / final, MuJoCo", lambda r: f"{_f(r['lyapunov']['mujoco']['initial'])} / "
     f"{_f(r['lyapunov']['mujoco']['final'])}"),
    ("time L rises, MuJoCo", lambda r: _pct(r["lyapunov"]["mujoco"]["rise_time_fraction"])),
    *((f"min {fam} ODE / MuJoCo", lambda r, fam=fam: f"{_f(r['min_avoidance'][fam]['ode'])} / "
       f"{_f(r['min_avoidance'][fam]['mujoco'])}") for fam in FAMILIES),
    ("steering beyond φ_max: ODE / MuJoCo commanded", lambda r: " / ".join(
        _pct(r["steering_beyond_fraction"][k]) for k in ("ode", "mujoco"))),
    ("lateral slip max / RMS [m/s]", lambda r: f"{_f(r['physics']['lateral_slip_max'])} / "
     f"{_f(r['physics']['lateral_slip_rms'])}"),
    ("actuator saturation (time)", lambda r: _pct(r["physics"]["saturation_fraction"])),
    ("samples with contact", lambda r: _f(r["physics"]["contact_samples"])),
)  # fmt: skip


def _metric_table(platforms: Mapping[str, Any]) -> str:
    names = list(platforms)
    rows = ["| metric | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, cell in _TABLE_ROWS:
        rows.append(f"| {label} | " + " | ".join(cell(platforms[p]) for p in names) + " |")
    return "\n".join(rows)


def _platform_section(platform: str, res: Mapping[str, Any], settings: Mapping[str, Any]) -> list[str]:
    out = [f"## {platform}: where and why", ""]
    out.append(_outcome_sentence(res))
    out.append(_timing_sentence(res))
    out.append(_resync_sentence(res))
    out += _origin_lines(res["resync"].get("origins", []))
    episodes = res["episodes"]
    if not episodes:
        limit, peak = settings["large_error_m"], _f(res["ee_error"]["max"])
        return out + ["", f"No large deviation: the time-aligned end-effector error stays below "
                      f"{limit:g} m (max {peak} m)."]  # fmt: skip
    out += [
        "",
        f"Large deviations (time-aligned end-effector error > {settings['large_error_m']:g} "
        f"m; {_shown(len(episodes), res['episode_count'])}, numbered {platform[0]}1… in "
        "`figures/paths.png`):",
        "",
    ]
    for j, ep in enumerate(episodes, start=1):
        out.append(_episode_line(platform[0], j, ep))
    tally = _cause_tally(episodes)
    if tally:
        out += [
            "",
            "Causes, by the total duration of the episodes they explain: "
            + ", ".join(f"{c} {d:.1f} s" for c, d in tally)
            + ".",
        ]
    return out


def _shown(shown: int, total: int) -> str:
    if shown == total:
        return "the only one" if total == 1 else f"all {total}"
    return f"the {shown} largest of {total}"


def _outcome_sentence(res: Mapping[str, Any]) -> str:
    o = res["outcome"]
    verdict = "agree" if o["agree"] else "DISAGREE"
    message = res.get("run", {}).get("message")
    detail = f" ({message})" if message else ""
    return f"Outcomes {verdict}: ODE {o['ode']}, MuJoCo {o['mujoco']}{detail}."


def _timing_sentence(res: Mapping[str, Any]) -> str:
    """Is the time-aligned error a different path or the same path at a different time?"""
    aligned, frechet = res["ee_error"]["max"], res["path"]["ee"]["frechet"]
    lag = res["lag"]["median_s"]
    lag_text = "n/a" if lag is None else f"{lag:+.2f} s"
    worst = res["lag"]
    text = (f"End-effector path Fréchet distance {_f(frechet)} m (furthest from the ODE path, "
            f"{_f(worst['off_path_max_m'])} m, at t = {worst['off_path_max_t']:.1f} s near "
            f"{_xy(worst['off_path_max_xy'])}) against a time-aligned max of {_f(aligned)} m "
            f"(RMS {_f(res['ee_error']['rms'])} m)")  # fmt: skip
    if max(aligned, frechet) <= LARGE_ERROR:
        return text + f": both within {LARGE_ERROR:g} m, the runs agree in space and in time."
    if frechet < LAG_RATIO * aligned:
        return text + (f": the paths are closer than the timing, so much of the aligned error is "
                       f"a time lag (median {lag_text} along the path).")  # fmt: skip
    return text + f": the paths themselves differ (median lag along the path {lag_text})."


def _resync_sentence(res: Mapping[str, Any]) -> str:
    """Where the local model error is large, and whether the aligned error is accumulated."""
    r = res["resync"]
    stats = r["stats"]["ee"]
    if stats["median"] is None:
        return "No re-synchronised error (the MuJoCo run is shorter than the horizon)."
    text = (
        f"Re-synchronised over h = {r['horizon_s']:g} s from {r['count']} states: model error "
        f"median {_f(stats['median'])} m, p90 {_f(stats['p90'])} m, max {_f(stats['max'])} m"
    )
    if r["skipped_outside_domain"]:
        text += f" ({r['skipped_outside_domain']} states outside the model's domain skipped)"
    large = [t for t, e in zip(r["t"], r["ee_error"], strict=True) if e is not None and e > LARGE_ERROR]
    if large:
        shown = ", ".join(f"{t:.1f}" for t in large[:5]) + (" …" if len(large) > 5 else "")
        text += f"; above {LARGE_ERROR:g} m at t = {shown} s ({len(large)} of {r['count']} points)"
    ratio = res["ee_error"]["rms"] / stats["median"] if stats["median"] > 0 else math.inf
    if ratio > ACCUMULATED_RATIO and res["ee_error"]["rms"] > LARGE_ERROR:
        return text + (
            f". The time-aligned RMS is {ratio:.3g}× the median: the deviation is "
            f"mostly carried over from where it arose, not produced all along."
        )
    return text + "."


def _origin_lines(origins: Sequence[Mapping[str, Any]]) -> list[str]:
    """One bullet per run of re-synchronisation points with large local model error, with the
    causes found in their windows."""
    if not origins:
        return []
    out = ["", f"Where the local model error exceeds {LARGE_ERROR:g} m:", ""]
    for o in origins:
        points = f"{o['points']} point{'s' if o['points'] > 1 else ''}"
        head = (f"- t = {o['t_start']:.1f}–{o['t_end']:.1f} s ({points}, re-synchronised error up "
                f"to {_f(o['resync_ee_max'])} m)")  # fmt: skip
        causes = "; ".join(f"*{c['cause']}*: {c['text']}" for c in o["causes"])
        out.append(f"{head}: {causes}." if causes else f"{head}: no indicator crosses its threshold.")
    return out


def _episode_line(prefix: str, j: int, ep: Mapping[str, Any]) -> str:
    head = (
        f"{j}. **{prefix}{j}** t = {ep['t_start']:.1f}–{ep['t_end']:.1f} s, peak "
        f"{ep['peak_error']:.2f} m at t = {ep['t_peak']:.1f} s near {_xy(ep['where'])}"
    )
    resync = (
        "no re-synchronisation point in the build-up"
        if ep["resync_ee_max"] is None
        else f"re-synchronised error in the build-up up to {_f(ep['resync_ee_max'])} m"
    )
    if ep["causes"]:
        causes = "; ".join(f"*{c['cause']}*: {c['text']}" for c in ep["causes"])
        return f"{head}: {causes} ({resync})."
    return head + (
        f": no indicator crosses its threshold (steering beyond φ_max {_pct(ep['turn_fraction'])}, "
        f"slip max {_f(ep['slip_max'])} m/s, saturation {_pct(ep['saturation_fraction'])}, "
        f"off-path {_f(ep['off_path_median'])} m of {_f(ep['median_error'])} m; {resync}): "
        "divergence carried over from earlier."
    )  # fmt: skip


def _cause_tally(episodes: Sequence[Mapping[str, Any]]) -> list[tuple[str, float]]:
    """Total episode duration per named cause, largest first."""
    total: dict[str, float] = {}
    for ep in episodes:
        for c in ep["causes"]:
            total[c["cause"]] = total.get(c["cause"], 0.0) + ep["t_end"] - ep["t_start"]
    return sorted(total.items(), key=lambda kv: -kv[1])
