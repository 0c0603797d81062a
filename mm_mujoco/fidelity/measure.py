"""Physics fidelity, measured: a MuJoCo run against the ideal model (system (2) under Theorem 1's
controller), as a typed result (:class:`PlatformFidelity`, :class:`Fidelity`) whose ``to_json()``
is what ``fidelity.json`` holds, judgements included. :mod:`mm_mujoco.fidelity.report` renders it;
:mod:`mm_mujoco.fidelity.compare` runs the backends and writes the files.

Metrics (the path metrics themselves are defined in :mod:`mm_mujoco.fidelity.metrics`):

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
  (:func:`mm_mujoco.fidelity.metrics.steering_beyond`). "Commanded" is (v0, ω0) = −G/δ at each sampled
  state, the speeds Theorem 1's controller drives towards (:func:`commanded_speeds`), for both runs.
- **physics** (MuJoCo only): max and RMS (over time) rear-axle lateral slip speed, fraction of time
  any actuator was saturated (and per actuator), the number of samples with robot–obstacle contact,
  and the backend's own fraction of physics steps in which the wheeled reference model clamped
  ω_ref to the turn limit.
- **resync**: the re-synchronised error. From K states x_mj(t_k) evenly spread along the MuJoCo run
  (t_k ≤ T − h), integrate the ideal model for h seconds with the same controller
  (:func:`mm_mujoco.ode.backend.propagate`) and compare its end state with x_mj(t_k + h): end-effector,
  platform-centre and heading errors against t_k, and their distribution (median, 90th percentile,
  max). States outside the model's domain are skipped and counted; a failed solve is recorded as
  null and counted. **origins**: runs of consecutive points whose error exceeds LARGE_ERROR, with
  the indicators over their windows [t_k, t_k + h] and their causes.
- **episodes**: large deviations, the intervals where the time-aligned end-effector error exceeds
  LARGE_ERROR (closer than MERGE_GAP merged; the MAX_EPISODES largest), each with the indicators
  measured over its build-up, from LOOKBACK seconds before the threshold crossing to the peak
  (steering beyond φ_max, standstill, slip, saturation per actuator, contact, re-synchronised
  error), the off-path distance against the lag over the whole interval, and the causes those
  numbers point to (:func:`_causes`).
- **judgement**: the verdicts the report states: ``space_time`` (``agree``: aligned error and
  Fréchet distance both ≤ LARGE_ERROR; ``time_lag``: Fréchet < LAG_RATIO × aligned max; else
  ``paths_differ``), ``accumulated`` (aligned RMS > ACCUMULATED_RATIO × the median
  re-synchronised error and > LARGE_ERROR: the deviation is carried over from where it arose),
  the re-synchronisation times above LARGE_ERROR, the causes tallied by episode duration, and
  the episodes no indicator explains (``carried_over``, numbered from 1).

The result types are in :mod:`mm_mujoco.fidelity.result`, the per-run signals (track, MuJoCo
indicators) in :mod:`mm_mujoco.fidelity.signals`; both re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any, cast

import numpy as np

from mm_mujoco.fidelity import metrics
from mm_mujoco.fidelity.result import (
    AngleError,
    Cause,
    CauseTime,
    Distribution,
    EePlatform,
    Episode,
    ErrorStats,
    Fidelity,
    Indicators,
    Judgement,
    Lag,
    Lyapunov,
    Origin,
    OutcomeAgreement,
    Pair,
    PathDistances,
    PathStats,
    Physics,  # noqa: F401
    PlatformFidelity,
    Resync,
    RunBrief,
    Series,
    Timing,
)
from mm_mujoco.fidelity.signals import (
    STANDSTILL_SPEED,
    Track,
    commanded_speeds,  # noqa: F401
    physics_summary,
    platform_centres,
    signals_of,
    track,
    wrap,
)
from mm_mujoco.lbcs.potentials import FAMILIES
from mm_mujoco.ode.backend import propagate
from mm_mujoco.robot_models import model_of
from mm_mujoco.robot_models.moving import MovingLoop
from mm_mujoco.runs.results import Run, finite_or_none
from mm_mujoco.scenario import Scenario

RESYNC_COUNT = 50  # K
RESYNC_HORIZON = 0.5  # h [s]
LARGE_ERROR = 0.1  # [m] time-aligned end-effector error that makes a large deviation
MERGE_GAP = 1.0  # [s] large-deviation intervals closer than this are one episode
LOOKBACK = 2.0  # [s] before an episode's threshold crossing, searched for its cause
MAX_EPISODES = 6  # the largest episodes reported, by peak error
SLIP_LIMIT = 0.05  # [m/s] lateral slip speed counted as slipping
CAUSE_FRACTION = 0.1  # an indicator active this share of an episode's window is named a cause
LAG_RATIO = 0.5  # off-path distance below this share of the aligned error: a time lag
ACCUMULATED_RATIO = 3.0  # aligned RMS over median resync error above this: divergence, not model


# ---------------------------------------------------------------------------------------------
# tracks and small helpers
# ---------------------------------------------------------------------------------------------


def _median(values: np.ndarray) -> float | None:
    """Median of the finite values, None if there are none."""
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else None


def pct(value: float | None) -> str:
    """A share as '12 %' ('n/a' for None), as the cause sentences and the report write it."""
    return "n/a" if value is None else f"{100 * value:.0f} %"


def fmt(value: Any, digits: int = 3) -> str:
    """A number with ``digits`` significant digits ('n/a' for None)."""
    return "n/a" if value is None else f"{value:.{digits}g}"


def length(value: float | None) -> str:
    """A distance in plain units: metres from 1 cm, else millimetres, else micrometres."""
    if value is None:
        return "n/a"
    size = abs(value)
    if size >= 0.01 or size == 0:
        return f"{value:.3g} m" if size >= 1 else f"{value:.2g} m"
    if size >= 1e-5:
        return f"{value * 1e3:.2g} mm"
    return f"{value * 1e6:.2g} µm"


def times(ratio: float | None) -> str:
    """A ratio as a reader says it: 'about 1400 times', '3.2 times'."""
    if ratio is None:
        return "n/a times"
    if ratio >= 100:
        return f"about {float(f'{ratio:.2g}'):.0f} times"
    return f"{ratio:.2g} times"


# ---------------------------------------------------------------------------------------------
# comparison of two runs
# ---------------------------------------------------------------------------------------------


def measure(
    ode_run: Run,
    mj_run: Run,
    *,
    resync_count: int = RESYNC_COUNT,
    resync_horizon: float = RESYNC_HORIZON,
    max_path_points: int = metrics.DEFAULT_MAX_POINTS,
) -> PlatformFidelity:
    """Every fidelity metric of ``mj_run`` against ``ode_run`` (module doc).

    Both runs must come from the same scenario (the re-synchronisation integrates ``mj_run``'s).
    """
    ref, other = track(ode_run), track(mj_run)
    ee = metrics.aligned_error(ref.t, ref.ee, other.t, other.ee)
    ee_path = metrics.path_distances(ref.ee, other.ee, max_path_points)
    centre_path = metrics.path_distances(ref.centre, other.centre, max_path_points)
    off_path, lag = metrics.lag_along_path(ref.t, ref.ee, other.t, other.ee)
    resync = resynchronised_error(mj_run, resync_count, resync_horizon)
    signals, ode_signals = signals_of(mj_run, other), signals_of(ode_run, ref)
    episodes, count = _episodes(ee, ref, other, off_path, lag, signals, ode_signals["turn"], resync)
    resync = replace(resync, origins=_model_error_origins(ref, other, signals, ode_signals["turn"], resync))
    ee_error = _error_stats(ee)
    agree = ode_run.outcome == mj_run.outcome
    path = PathStats(
        PathDistances(ee_path.frechet, ee_path.hausdorff),
        PathDistances(centre_path.frechet, centre_path.hausdorff),
        EePlatform(ee_path.spacing, centre_path.spacing),
    )
    return PlatformFidelity(
        outcome=OutcomeAgreement(str(ode_run.outcome), str(mj_run.outcome), agree),
        timing=_timing(ode_run, ref, mj_run, other),
        ee_error=ee_error,
        platform_error=_error_stats(metrics.aligned_error(ref.t, ref.centre, other.t, other.centre)),
        heading_error=_heading_error(ref, other),
        path=path,
        lag=_lag_summary(off_path, lag, other),
        final_position_difference=EePlatform(
            float(np.linalg.norm(other.ee[-1] - ref.ee[-1])),
            float(np.linalg.norm(other.centre[-1] - ref.centre[-1])),
        ),
        lyapunov=Pair(_lyapunov_summary(ode_run), _lyapunov_summary(mj_run)),
        min_avoidance={
            f: Pair(finite_or_none(np.min(ode_run.minima[:, i])), finite_or_none(np.min(mj_run.minima[:, i])))
            for i, f in enumerate(FAMILIES)
        },
        steering_beyond_fraction=Pair(
            metrics.time_fraction(ref.t, ode_signals["turn"]), metrics.time_fraction(other.t, signals["turn"])
        ),
        physics=physics_summary(mj_run, other, signals),
        resync=resync,
        episodes=episodes,
        episode_count=count,
        judgement=_judgement(ee_error, path.ee.frechet, resync, episodes),
        series=Series(ee.t, ee.error, other.t, off_path),
    )


def _timing(ode_run: Run, ref: Track, mj_run: Run, other: Track) -> Timing:
    sc = ode_run.scenario
    arrive = [
        metrics.first_entry_time(tr.t, tr.ee, sc.target_center, sc.target_radius) for tr in (ref, other)
    ]
    first, second = arrive
    ratio = second / first if first is not None and second is not None and first > 0 else None
    return Timing(Pair(ode_run.t_final, mj_run.t_final), Pair(first, second), ratio)


def _error_stats(err: metrics.AlignedError) -> ErrorStats:
    return ErrorStats(err.rms, err.max, err.end, err.t_overlap)


def _heading_error(ref: Track, other: Track) -> AngleError:
    grid = metrics.common_grid(ref.t, other.t)
    diff = np.abs(wrap(np.interp(grid, ref.t, ref.heading) - np.interp(grid, other.t, other.heading)))
    return AngleError(metrics.time_rms(grid, diff), float(diff.max()), float(diff[-1]))


def _lag_summary(off_path: np.ndarray, lag: np.ndarray, other: Track) -> Lag:
    moving = lag[np.isfinite(lag)]
    worst = int(np.argmax(off_path))
    return Lag(
        median_s=_median(moving),
        p90_abs_s=float(np.percentile(np.abs(moving), 90)) if moving.size else None,
        off_path_median_m=float(np.median(off_path)),
        off_path_max_m=float(off_path[worst]),
        off_path_max_t=float(other.t[worst]),
        off_path_max_xy=tuple(other.ee[worst].tolist()),
    )


def _lyapunov_summary(run: Run) -> Lyapunov:
    t, lyap = run.t, run.L
    finite = np.isfinite(lyap)
    t, lyap = t[finite], lyap[finite]
    if lyap.size < 2 or t[-1] <= t[0]:
        return Lyapunov(
            finite_or_none(lyap[0]) if lyap.size else None,
            finite_or_none(lyap[-1]) if lyap.size else None,
            0.0,
            0.0,
        )
    step = np.diff(lyap)
    rising = step > 1e-12 * np.maximum(np.abs(lyap[:-1]), 1.0)
    return Lyapunov(
        float(lyap[0]),
        float(lyap[-1]),
        float(np.sum(np.diff(t)[rising]) / (t[-1] - t[0])),
        float(np.sum(step[rising])),
    )


def _judgement(ee: ErrorStats, frechet: float, resync: Resync, episodes: Sequence[Episode]) -> Judgement:
    """The verdicts (module doc, **judgement**) from the measured numbers."""
    if max(ee.max, frechet) <= LARGE_ERROR:
        space_time = "agree"
    elif frechet < LAG_RATIO * ee.max:
        space_time = "time_lag"
    else:
        space_time = "paths_differ"
    median = resync.stats["ee"].median
    ratio = None if median is None else (ee.rms / median if median > 0 else math.inf)
    accumulated = ratio is not None and ratio > ACCUMULATED_RATIO and ee.rms > LARGE_ERROR
    above = tuple(
        t for t, e in zip(resync.t, resync.ee_error, strict=True) if e is not None and e > LARGE_ERROR
    )
    total: dict[str, float] = {}
    for ep in episodes:
        for c in ep.causes:
            total[c.cause] = total.get(c.cause, 0.0) + ep.t_end - ep.t_start
    tally = tuple(CauseTime(c, d) for c, d in sorted(total.items(), key=lambda kv: -kv[1]))
    carried = tuple(j for j, ep in enumerate(episodes, start=1) if not ep.causes)
    return Judgement(space_time, accumulated, ratio, above, tally, carried)


# ---------------------------------------------------------------------------------------------
# MuJoCo indicators: steering demand, slip, saturation, contact
# ---------------------------------------------------------------------------------------------


# ---------------------------------------------------------------------------------------------
# re-synchronised error
# ---------------------------------------------------------------------------------------------


def resynchronised_error(run: Run, count: int = RESYNC_COUNT, horizon: float = RESYNC_HORIZON) -> Resync:
    """Model error over ``horizon`` seconds from ``count`` states along ``run`` (module doc)."""
    tr = track(run)
    scenario = run.scenario
    usable = np.count_nonzero(tr.t <= tr.t[-1] - horizon + 1e-9)
    picks: np.ndarray | list[int] = []
    if usable and count:
        picks = np.unique(np.linspace(0, usable - 1, count).round().astype(int))
    model = model_of(scenario)
    avoid_args = model.avoidance_args(model.kernel_args(scenario))
    moving = MovingLoop(scenario) if scenario.moving else None  # the obstacles at each start's t
    targets = run.extra_arrays.get("target")  # a guided run: propagate towards the active leg's
    times, errors, skipped = [], [], 0
    for i in picks:
        start, t0 = tr.state[i], float(tr.t[i])
        minima = model.family_minima(avoid_args, start) if moving is None else moving.family_minima(t0, start)
        if np.any(minima <= 0):
            skipped += 1
            continue
        predicted = propagate(scenario, start, horizon, None if targets is None else targets[i], t0)
        actual = metrics.interpolate(tr.t, tr.state, np.array([tr.t[i] + horizon]))[0]
        errors.append(_state_errors(scenario, predicted, actual))
        times.append(float(tr.t[i]))
    errs = np.array(errors).reshape(-1, 3)
    column = [tuple(finite_or_none(v) for v in errs[:, j]) for j in range(3)]
    return Resync(
        count=len(times),
        horizon_s=horizon,
        skipped_outside_domain=skipped,
        solver_failures=int(np.count_nonzero(~np.isfinite(errs[:, 0]))),
        t=tuple(times),
        ee_error=column[0],
        platform_error=column[1],
        heading_error=column[2],
        stats={name: _distribution(errs[:, j]) for j, name in enumerate(("ee", "platform", "heading"))},
    )


def _state_errors(scenario: Scenario, predicted: np.ndarray, actual: np.ndarray) -> list[float]:
    """End-effector [m], platform-centre [m] and heading [rad] error (NaN if the solver failed)."""
    if not np.all(np.isfinite(predicted)):
        return [math.nan] * 3
    centres = platform_centres(scenario, np.stack([predicted, actual]))
    return [
        float(np.linalg.norm(predicted[:2] - actual[:2])),
        float(np.linalg.norm(centres[0] - centres[1])),
        float(abs(wrap(predicted[2] - actual[2]))),
    ]


def _distribution(values: np.ndarray) -> Distribution:
    values = values[np.isfinite(values)]
    if not values.size:
        return Distribution(None, None, None, None)
    return Distribution(
        float(np.median(values)), float(np.percentile(values, 90)), float(values.max()), float(values.mean())
    )


# ---------------------------------------------------------------------------------------------
# large deviations and their causes
# ---------------------------------------------------------------------------------------------


def _episodes(
    ee: metrics.AlignedError,
    ref: Track,
    other: Track,
    off_path: np.ndarray,
    lag: np.ndarray,
    signals: Mapping[str, Any],
    ode_turn: np.ndarray,
    resync: Resync,
) -> tuple[tuple[Episode, ...], int]:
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
        ind = _indicators(
            ref, other, signals, ode_turn, [build], f"the build-up t = {build[0]:.1f}–{build[1]:.1f} s"
        )
        off, err, lag_s = _median(off_path[inside]), float(np.median(ee.error[i0:i1])), _median(lag[inside])
        out.append(
            Episode(
                t_start=start,
                t_end=end,
                t_peak=t_peak,
                peak_error=float(ee.error[peak]),
                median_error=err,
                where=tuple(metrics.interpolate(other.t, other.ee, ee.t[peak : peak + 1])[0].tolist()),
                off_path_median=off,
                lag_median_s=lag_s,
                indicators=ind,
                resync_ee_max=_resync_max(resync, *build),
                causes=_causes(ind, off, err, lag_s),
            )
        )
    return tuple(out), total


def _model_error_origins(
    ref: Track, other: Track, signals: Mapping[str, Any], ode_turn: np.ndarray, resync: Resync
) -> tuple[Origin, ...]:
    """Where the local model error is large: runs of consecutive re-synchronisation points whose
    end-effector error exceeds LARGE_ERROR, with the indicators over their windows [t_k, t_k + h]
    (the time between two points is not looked at: nothing is known there)."""
    h = resync.horizon_s
    above = [e is not None and e > LARGE_ERROR for e in resync.ee_error]
    out = []
    for i0, i1 in metrics.intervals(above):
        starts = resync.t[i0:i1]
        spans = [(t, t + h) for t in starts]
        where = (
            f"t = {starts[0]:.1f}–{starts[0] + h:.1f} s"
            if len(starts) == 1
            else f"the {len(starts)} windows of {h:g} s from t = {starts[0]:.1f} to {starts[-1]:.1f} s"
        )
        ind = _indicators(ref, other, signals, ode_turn, spans, where)
        out.append(
            Origin(
                t_start=starts[0],
                t_end=starts[-1] + h,
                points=len(starts),
                resync_ee_max=max(cast("tuple[float, ...]", resync.ee_error[i0:i1])),  # all > LARGE
                indicators=ind,
                causes=_causes(ind, None, 0.0, None),
            )
        )
    return tuple(out)


def _indicators(
    ref: Track,
    other: Track,
    signals: Mapping[str, Any],
    ode_turn: np.ndarray,
    spans: Sequence[tuple[float, float]],
    where: str,
) -> Indicators:
    """The cause indicators over the union of time spans [a, b] of the MuJoCo run (and the ODE's
    turn demand over the same spans); ``where`` names the spans in sentences."""
    window = _in_spans(other.t, spans)
    ode_window = _in_spans(ref.t, spans)
    contact = signals["contact"]
    return Indicators(
        spans=[list(span) for span in spans] if len(spans) > 1 else list(spans[0]),
        where_text=where,
        turn_fraction=_share(other.t, signals["turn"], window),
        ode_turn_fraction=_share(ref.t, ode_turn, ode_window),
        standstill_fraction=_share(other.t, signals["standstill"], window),
        slip_max=_peak(signals["slip"], window),
        slip_fraction=_share(other.t, _above(signals["slip"], SLIP_LIMIT), window),
        saturation_fraction=_share(other.t, signals["saturated"], window),
        saturated_actuators=_saturated_actuators(other.t, signals, window),
        contact_samples=None if contact is None else int(np.count_nonzero(contact[window])),
    )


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
    shares = {name: _share(t, by[:, a], window) or 0.0 for a, name in enumerate(signals["actuators"])}
    return {k: v for k, v in sorted(shares.items(), key=lambda kv: -kv[1]) if v >= CAUSE_FRACTION}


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


def _resync_max(resync: Resync, start: float, end: float) -> float | None:
    picked = [
        e for t, e in zip(resync.t, resync.ee_error, strict=True) if start <= t <= end and e is not None
    ]
    return max(picked) if picked else None


def _causes(s: Indicators, off: float | None, err: float, lag: float | None) -> tuple[Cause, ...]:
    """The indicators of one window that cross their thresholds, strongest first.

    The window is an episode's build-up or a model-error origin's re-synchronisation windows.
    turn limit: the commanded speeds (MuJoCo's or the ODE's) needed steering beyond φ_max for at
    least CAUSE_FRACTION of the window; slip: |lateral slip| > SLIP_LIMIT for that share;
    saturation: any actuator saturated for that share; contact: any robot contact; time lag: over
    the interval the median off-path distance ``off`` is below LAG_RATIO × the median aligned
    error ``err`` (``lag``: the median lag). Each cause has a name, a score in [0, 1] (the share
    of the window it was active, for the time lag 1 − off/err) and a sentence of the numbers.
    """
    window = s.where_text
    found = []
    turn = max(s.turn_fraction or 0.0, s.ode_turn_fraction or 0.0)
    if turn >= CAUSE_FRACTION:
        found.append(
            (
                "turn limit",
                turn,
                (
                    f"the commanded yaw rate needed steering beyond φ_max for {pct(s.turn_fraction)} "
                    f"of {window}{_ode_turn_note(s.ode_turn_fraction)}, with "
                    f"v0 ≈ 0 for {pct(s.standstill_fraction)}"
                ),
            )
        )
    slip = s.slip_fraction or 0.0
    if slip >= CAUSE_FRACTION:
        found.append(
            (
                "slip",
                slip,
                (
                    f"lateral slip above {SLIP_LIMIT:g} m/s for {pct(s.slip_fraction)} of {window}, "
                    f"up to {s.slip_max:.2f} m/s"
                ),
            )
        )
    saturation = s.saturation_fraction or 0.0
    if saturation >= CAUSE_FRACTION:
        found.append(
            (
                "saturation",
                saturation,
                f"an actuator saturated for {pct(s.saturation_fraction)} of {window}"
                + _actuator_list(s.saturated_actuators),
            )
        )
    if s.contact_samples:
        found.append(("contact", 1.0, f"contact with an obstacle in {s.contact_samples} samples"))
    if off is not None and lag is not None and err > 0 and off < LAG_RATIO * err:
        found.append(
            (
                "time lag",
                1.0 - off / err,
                (
                    f"the MuJoCo end-effector stays {length(off)} (median) from the ODE path while the "
                    f"time-aligned error is {err:.2f} m: it runs {abs(lag):.2f} s "
                    f"{'behind' if lag > 0 else 'ahead of'} the ODE"
                ),
            )
        )
    found.sort(key=lambda c: -c[1])
    return tuple(Cause(name, float(score), text) for name, score, text in found)


def _ode_turn_note(fraction: float | None) -> str:
    """The ODE's own turn demand over the same time, when the ODE run covers it."""
    return "" if fraction is None else f" (the ODE model's for {pct(fraction)})"


def _actuator_list(shares: Mapping[str, float]) -> str:
    if not shares:
        return ""
    return " (" + ", ".join(f"{name} {pct(v)}" for name, v in shares.items()) + ")"


def settings(resync_count: int, resync_horizon: float) -> dict[str, Any]:
    """The thresholds a comparison ran with (``fidelity.json`` ``settings``)."""
    return {
        "resync_count": resync_count,
        "resync_horizon_s": resync_horizon,
        "large_error_m": LARGE_ERROR,
        "lookback_s": LOOKBACK,
        "slip_limit_m_s": SLIP_LIMIT,
        "standstill_speed_m_s": STANDSTILL_SPEED,
    }


def measure_all(
    ode_run: Run,
    mj_runs: Mapping[str, Run],
    *,
    resync_count: int = RESYNC_COUNT,
    resync_horizon: float = RESYNC_HORIZON,
    **options: Any,
) -> Fidelity:
    """Each MuJoCo run measured against the ODE run: the whole :class:`Fidelity` result."""
    sc = ode_run.scenario
    results = {
        p: measure(ode_run, run, resync_count=resync_count, resync_horizon=resync_horizon, **options)
        for p, run in mj_runs.items()
    }
    return Fidelity(
        scenario={
            "n_links": sc.n,
            "random_seed": sc.random_seed,
            "target_center": sc.target_center.tolist(),
            "target_radius": sc.target_radius,
        },
        settings=settings(resync_count, resync_horizon),
        ode=RunBrief.of(ode_run),
        runs={p: RunBrief.of(run) for p, run in mj_runs.items()},
        platforms=results,
    )
