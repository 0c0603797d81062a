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
- **lag**: for every MuJoCo sample, the distance to the nearest point of the ODE end-effector path
  (off-path) and the time difference to the ODE's passage there (lag > 0: MuJoCo behind).
- **final_position_difference**: |end − end| of the end-effectors and of the platform centres,
  whatever the two end times.
- **lyapunov**: L at the start and end of each run, the fraction of time L increased between
  samples and the total increase (Theorem 1 forbids any in the ideal model).
- **min_avoidance**: the minimum over the run of each avoidance family W, EO, RO, S, U (> 0 is safe).
- **steering_beyond_fraction**: fraction of time the commanded (v0, ω0) needed a steering angle
  beyond φ_max, |atan(ℓ0 ω0 / v0)| > φ_max, turning at v0 ≈ 0 counted as beyond
  (:func:`mm_mujoco.metrics.steering_beyond`); for the ODE the state's own (v0, ω0).
- **physics** (MuJoCo only): max and RMS (over time) rear-axle lateral slip speed, fraction of time
  any actuator was saturated, the number of samples with robot–obstacle contact.
- **resync**: the re-synchronised error. From K states x_mj(t_k) evenly spread along the MuJoCo run
  (t_k ≤ T − h), integrate the ideal model for h seconds with the same controller
  (:func:`mm_mujoco.ode.propagate`) and compare its end state with x_mj(t_k + h): end-effector,
  platform-centre and heading errors against t_k, and their distribution (median, 90th percentile,
  max). It measures the model error over a short horizon, free of the divergence accumulated
  before t_k. States outside the model's domain (some avoidance function ≤ 0, e.g. a speed beyond
  its bound) are skipped and counted.
- **episodes**: large deviations, the intervals where the time-aligned end-effector error exceeds
  LARGE_ERROR, each with the indicators measured over it and the LOOKBACK seconds before it
  (steering beyond φ_max, standstill, slip, saturation, contact, off-path distance against lag,
  re-synchronised error), and the causes those numbers point to.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import metrics
from .errors import ConfigError
from .kinematics import body_centres
from .ode import family_minima_kernel_args, propagate, state_minima
from .potentials import FAMILIES
from .results import Run, load_run, prepare_run_dir, write_json
from .scenario import Scenario

PLATFORMS = ("wheeled", "ideal")
RESYNC_COUNT = 50  # K
RESYNC_HORIZON = 0.5  # h [s]
LARGE_ERROR = 0.1  # [m] time-aligned end-effector error that makes a large deviation
MERGE_GAP = 1.0  # [s] large-deviation intervals closer than this are one episode
LOOKBACK = 2.0  # [s] window before an episode searched for its cause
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
        heading=state[:, 2],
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
    off_path, lag = metrics.lag_along_path(ref.t, ref.ee, other.t, other.ee, ee_path.spacing)
    resync = resynchronised_error(mj_run, resync_count, resync_horizon)
    signals = _signals(mj_run, other)
    result: dict[str, Any] = {
        "outcome": {"ode": ode_run.outcome, "mujoco": mj_run.outcome,
                    "agree": ode_run.outcome == mj_run.outcome},  # fmt: skip
        "timing": _timing(ode_run, ref, mj_run, other),
        "ee_error": _error_summary(ee),
        "platform_error": _error_summary(
            metrics.aligned_error(ref.t, ref.centre, other.t, other.centre)
        ),
        "heading_error": _heading_error(ref, other),
        "path": {
            "ee": {"frechet": ee_path.frechet, "hausdorff": ee_path.hausdorff},
            "platform": {"frechet": centre_path.frechet, "hausdorff": centre_path.hausdorff},
            "resample_spacing_m": {"ee": ee_path.spacing, "platform": centre_path.spacing},
        },
        "lag": _lag_summary(off_path, lag),
        "final_position_difference": {
            "ee": float(np.linalg.norm(other.ee[-1] - ref.ee[-1])),
            "platform": float(np.linalg.norm(other.centre[-1] - ref.centre[-1])),
        },
        "lyapunov": {"ode": _lyapunov_summary(ode_run), "mujoco": _lyapunov_summary(mj_run)},
        "min_avoidance": {
            f: {"ode": _num(np.min(ode_run.minima[:, i])), "mujoco": _num(np.min(mj_run.minima[:, i]))}
            for i, f in enumerate(FAMILIES)
        },
        "steering_beyond_fraction": {
            "ode": metrics.time_fraction(ref.t, _beyond(ode_run.scenario, *_speeds(ode_run, ref))),
            "mujoco": metrics.time_fraction(other.t, signals["turn"]),
        },
        "physics": _physics_summary(mj_run, other, signals),
        "resync": resync,
    }
    result["episodes"] = _episodes(ee, ref, other, off_path, lag, signals, resync, ode_run)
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


def _lag_summary(off_path: np.ndarray, lag: np.ndarray) -> dict[str, float]:
    return {
        "median_s": float(np.median(lag)),
        "p90_abs_s": float(np.percentile(np.abs(lag), 90)),
        "off_path_median_m": float(np.median(off_path)),
        "off_path_max_m": float(off_path.max()),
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


def _speeds(run: Run, track: _Track) -> tuple[np.ndarray, np.ndarray]:
    """The commanded (v0, ω0) per sample: the backend's speed references if it recorded them
    (``nu_ref``), else the state's own speeds (the ideal model follows its commands exactly)."""
    count = track.t.size
    ref = run.extra_arrays.get("nu_ref")
    source = ref[:count] if ref is not None else track.state[:, run.scenario.n + 3 :]
    return source[:, 0], source[:, 1]


def _beyond(scenario: Scenario, v0: np.ndarray, omega0: np.ndarray) -> np.ndarray:
    return metrics.steering_beyond(v0, omega0, scenario.platform_length, scenario.phi_max)


def _extra(run: Run, name: str, count: int) -> np.ndarray | None:
    values = run.extra_arrays.get(name)
    return None if values is None else np.asarray(values)[:count]


def _signals(run: Run, track: _Track) -> dict[str, np.ndarray | None]:
    """Per-sample indicators on the run's samples (None where the backend does not record one)."""
    count = track.t.size
    v0, omega0 = _speeds(run, track)
    slip = _extra(run, "lateral_slip", count)
    saturated = _extra(run, "saturated", count)
    contacts = _extra(run, "contacts", count)
    return {
        "turn": _beyond(run.scenario, v0, omega0),
        "standstill": np.abs(v0) < STANDSTILL_SPEED,
        "slip": None if slip is None else np.abs(slip.astype(float)),
        "saturated": None if saturated is None else saturated.reshape(count, -1).any(axis=1),
        "contact": None if contacts is None else contacts.astype(float) > 0,
    }


def _physics_summary(run: Run, track: _Track, signals: Mapping[str, Any]) -> dict[str, Any]:
    t = track.t
    slip, sat, contact = signals["slip"], signals["saturated"], signals["contact"]
    return {
        "lateral_slip_max": None if slip is None else float(slip.max()),
        "lateral_slip_rms": None if slip is None else metrics.time_rms(t, slip),
        "saturation_fraction": None if sat is None else metrics.time_fraction(t, sat),
        "contact_samples": None if contact is None else int(np.count_nonzero(contact)),
        "platform": run.extra_summary.get("platform"),
    }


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
        "t": times, "ee_error": errs[:, 0].tolist(), "platform_error": errs[:, 1].tolist(),
        "heading_error": errs[:, 2].tolist(),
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
    signals: Mapping[str, Any], resync: Mapping[str, Any], ode_run: Run,
) -> list[dict[str, Any]]:  # fmt: skip
    """The largest intervals where the aligned ee error exceeds LARGE_ERROR, with their causes."""
    spans = _merge(metrics.intervals(ee.error > LARGE_ERROR), ee.t, MERGE_GAP)
    spans = sorted(spans, key=lambda s: -ee.error[s[0] : s[1]].max())[:MAX_EPISODES]
    ode_turn = _beyond(ode_run.scenario, *_speeds(ode_run, ref))
    out = []
    for i0, i1 in sorted(spans):
        start, end = float(ee.t[i0]), float(ee.t[i1 - 1])
        peak = i0 + int(np.argmax(ee.error[i0:i1]))
        inside = (other.t >= start) & (other.t <= end)
        window = (other.t >= start - LOOKBACK) & (other.t <= end)
        ode_window = (ref.t >= start - LOOKBACK) & (ref.t <= end)
        stats = {
            "t_start": start, "t_end": end, "t_peak": float(ee.t[peak]),
            "peak_error": float(ee.error[peak]), "median_error": float(np.median(ee.error[i0:i1])),
            "where": metrics.interpolate(other.t, other.ee, ee.t[peak : peak + 1])[0].tolist(),
            "off_path_median": _median(off_path[inside]), "lag_median_s": _median(lag[inside]),
            "turn_fraction": _share(other.t, signals["turn"], window),
            "ode_turn_fraction": _share(ref.t, ode_turn, ode_window),
            "standstill_fraction": _share(other.t, signals["standstill"], window),
            "slip_max": _peak(signals["slip"], window),
            "slip_fraction": _share(other.t, _above(signals["slip"], SLIP_LIMIT), window),
            "saturation_fraction": _share(other.t, signals["saturated"], window),
            "contact_samples": (None if signals["contact"] is None
                                else int(np.count_nonzero(signals["contact"][window]))),
            "resync_ee_max": _resync_max(resync, start - LOOKBACK, end),
        }  # fmt: skip
        stats["causes"] = _causes(stats)
        out.append(stats)
    return out


def _merge(spans: Sequence[tuple[int, int]], t: np.ndarray, gap: float) -> list[tuple[int, int]]:
    merged: list[tuple[int, int]] = []
    for a, b in spans:
        if merged and t[a] - t[merged[-1][1] - 1] < gap:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    return merged


def _median(values: np.ndarray) -> float | None:
    return float(np.median(values)) if values.size else None


def _share(t: np.ndarray, mask: np.ndarray | None, window: np.ndarray) -> float | None:
    """Time fraction of ``window`` (a sample mask) during which ``mask`` holds."""
    if mask is None or not window.any():
        return None
    return metrics.time_fraction(t[window], mask[window])


def _peak(values: np.ndarray | None, window: np.ndarray) -> float | None:
    return None if values is None or not window.any() else float(values[window].max())


def _above(values: np.ndarray | None, limit: float) -> np.ndarray | None:
    return None if values is None else values > limit


def _resync_max(resync: Mapping[str, Any], start: float, end: float) -> float | None:
    picked = [e for t, e in zip(resync["t"], resync["ee_error"], strict=True)
              if start <= t <= end and math.isfinite(e)]  # fmt: skip
    return max(picked) if picked else None


def _causes(s: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The indicators of one episode that cross their thresholds, strongest first.

    Each cause has a name, a score in [0, 1] (the share of the window it was active, or for the
    time lag 1 − off-path/aligned error) and a sentence built from the measured numbers.
    """
    window = f"t = {s['t_start'] - LOOKBACK:.1f}–{s['t_end']:.1f} s"
    found = []
    turn = max(s["turn_fraction"] or 0.0, s["ode_turn_fraction"] or 0.0)
    if turn >= CAUSE_FRACTION:
        found.append(("turn limit", turn, (
            f"the commanded yaw rate needed steering beyond φ_max for {_pct(s['turn_fraction'])} "
            f"of {window} (the ODE's own motion for {_pct(s['ode_turn_fraction'])}), with "
            f"v0 ≈ 0 for {_pct(s['standstill_fraction'])}")))  # fmt: skip
    if (s["slip_fraction"] or 0.0) >= CAUSE_FRACTION:
        found.append(("slip", s["slip_fraction"], (
            f"lateral slip above {SLIP_LIMIT:g} m/s for {_pct(s['slip_fraction'])} of {window}, "
            f"up to {s['slip_max']:.2f} m/s")))  # fmt: skip
    if (s["saturation_fraction"] or 0.0) >= CAUSE_FRACTION:
        found.append(("saturation", s["saturation_fraction"], (
            f"an actuator saturated for {_pct(s['saturation_fraction'])} of {window}")))
    if s["contact_samples"]:
        found.append(("contact", 1.0, f"contact with an obstacle in {s['contact_samples']} samples"))
    off, err = s["off_path_median"], s["median_error"]
    if off is not None and err > 0 and off < LAG_RATIO * err:
        found.append(("time lag", 1.0 - off / err, (
            f"the MuJoCo end-effector stays {off:.2f} m (median) from the ODE path while the "
            f"time-aligned error is {err:.2f} m: it runs {s['lag_median_s']:+.2f} s "
            f"{'behind' if s['lag_median_s'] > 0 else 'ahead of'} the ODE")))  # fmt: skip
    found.sort(key=lambda c: -c[1])
    return [{"cause": name, "score": float(score), "text": text} for name, score, text in found]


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
        raise ConfigError(
            f"platform: {bad[0] if bad else 'none'!r} is not one of {', '.join(PLATFORMS)}"
        )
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
    from .compare_report import fidelity_figures, fidelity_markdown

    out = Path(out_dir)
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
    }  # fmt: skip
    write_json(out / "fidelity.json", data)
    figures = fidelity_figures(ode_run, mj_runs, results, out / "figures")
    (out / "fidelity.md").write_text(fidelity_markdown(data, [f.relative_to(out) for f in figures]))
    return data


def _brief(run: Run) -> dict[str, Any]:
    return {"backend": run.backend, "outcome": run.outcome, "message": run.message,
            "t_final": run.t_final, "final_distance": _num(run.final_distance),
            "wall_time_s": float(run.wall_time_s)}  # fmt: skip
