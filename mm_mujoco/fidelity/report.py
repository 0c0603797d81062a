"""The fidelity report: ``fidelity.md`` and ``figures/`` drawn from a measured
:class:`~mm_mujoco.fidelity.measure.Fidelity` (every number and verdict is the result's; the figures
also plot the runs it compared). Nothing here measures.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from mm_mujoco.fidelity.measure import LARGE_ERROR, fmt, length, pct, times, track
from mm_mujoco.fidelity.result import Episode, Fidelity, Origin, PlatformFidelity
from mm_mujoco.lbcs.potentials import FAMILIES
from mm_mujoco.report.plots import (
    STYLE,
    TRANSIENT_S,
    describe_run,
    draw_workspace,
    paper_layout,
    save_figure,
)
from mm_mujoco.runs.results import Run

FIGURES = ("paths.png", "errors.png", "lyapunov.png", "speeds_controls.png")
COLOURS = {"ode": "black", "wheeled": "tab:red", "ideal": "tab:blue"}
OTHER_COLOUR = "tab:green"


# ---------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------


def fidelity_figures(
    fidelity: Fidelity, ode_run: Run, mj_runs: Mapping[str, Run], out_dir: str | Path
) -> list[Path]:
    """Write the comparison figures (FIGURES) into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    builders = (paths_figure, errors_figure, lyapunov_figure, speeds_controls_figure)
    with matplotlib.rc_context(STYLE):
        return [save_figure(build(fidelity, ode_run, mj_runs), out / name)
                for name, build in zip(FIGURES, builders, strict=True)]  # fmt: skip


def _colour(key: str) -> str:
    return COLOURS.get(key, OTHER_COLOUR)


def _runs(ode_run: Run, mj_runs: Mapping[str, Run]) -> list[tuple[str, str, Run]]:
    """(key, legend label, run) for the ODE run and each MuJoCo platform run."""
    return [("ode", "ODE (ideal model)", ode_run)] + [(p, f"MuJoCo {p}", run) for p, run in mj_runs.items()]


def paths_figure(fidelity: Fidelity, ode_run: Run, mj_runs: Mapping[str, Run]) -> Figure:
    """End-effector (solid) and platform-centre (dashed) paths of every run over the workspace,
    each large-deviation episode's peak marked; on the right a zoom on the point where a MuJoCo
    end-effector path is furthest from the ODE path."""
    results = fidelity.platforms
    fig = Figure(figsize=(12.0, 7.4), layout="constrained")
    whole, zoom = fig.subplots(1, 2, width_ratios=[1.6, 1])
    for ax in (whole, zoom):
        draw_workspace(ax, ode_run.scenario)
        _draw_paths(ax, ode_run, mj_runs, results)
    if results:
        key = max(results, key=lambda p: results[p].lag.off_path_max_m)
        lag = results[key].lag
        half = max(1.5, 4.0 * lag.off_path_max_m)
        (x, y) = lag.off_path_max_xy
        zoom.set_xlim(x - half, x + half)
        zoom.set_ylim(y - half, y + half)
        zoom.set_title(f"zoom: {key} furthest from the ODE path,\n{lag.off_path_max_m:.3f} m at "
                       f"t = {lag.off_path_max_t:.1f} s")  # fmt: skip
    fig.suptitle("End-effector (solid) and platform-centre (dashed) paths; "
                 "circles: peaks of large deviations (numbered as in fidelity.md)")  # fmt: skip
    whole.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=2, frameon=False)
    return fig


def _draw_paths(
    ax: Axes, ode_run: Run, mj_runs: Mapping[str, Run], results: Mapping[str, PlatformFidelity]
) -> None:
    """The MuJoCo paths wide and translucent under the thin ODE path, so both stay visible."""
    for key, label, run in reversed(_runs(ode_run, mj_runs)):
        tr = track(run)
        colour = _colour(key)
        lw, alpha = (1.0, 1.0) if key == "ode" else (2.4, 0.6)
        ax.plot(tr.ee[:, 0], tr.ee[:, 1], "-", color=colour, lw=lw, alpha=alpha, zorder=4,
                label=f"{label}: end-effector")  # fmt: skip
        ax.plot(tr.centre[:, 0], tr.centre[:, 1], "--", color=colour, lw=0.8 * lw, alpha=alpha,
                zorder=4)  # fmt: skip
        episodes = results[key].episodes if key in results else ()
        for j, ep in enumerate(episodes, start=1):
            ax.plot(*ep.where, "o", mfc="none", mec=colour, mew=1.6, ms=12, zorder=6)
            # the episode's mark, large and haloed so it reads over paths and obstacles
            ax.annotate(f"{key[0]}{j}", ep.where, xytext=(7, 7), textcoords="offset points", color=colour,
                        fontsize=12, fontweight="bold", zorder=7,
                        path_effects=[patheffects.withStroke(linewidth=3, foreground="white")])  # fmt: skip
    ax.plot(*ode_run.state[0, :2], "s", color="black", ms=6, zorder=8, label="start")


def errors_figure(fidelity: Fidelity, ode_run: Run, mj_runs: Mapping[str, Run]) -> Figure:
    """Top: time-aligned end-effector error and off-path distance against t, re-synchronised
    errors as markers. Bottom: the distribution of the re-synchronised end-effector error."""
    fig = Figure(figsize=(10.0, 7.0), layout="constrained")
    top, bottom = fig.subplots(2, 1)
    floor = 1e-6  # log axes: exact agreement is drawn at the floor
    for p, result in fidelity.platforms.items():
        colour, res, series = _colour(p), result.resync, result.series
        top.plot(series.aligned_t, np.maximum(series.aligned_error, floor), "-", color=colour, lw=1.1,
                 label=f"{p}: time-aligned error")  # fmt: skip
        top.plot(series.off_path_t, np.maximum(series.off_path, floor), ":", color=colour, lw=1.0,
                 label=f"{p}: distance to the ODE path")  # fmt: skip
        values = np.maximum(np.array([np.nan if e is None else e for e in res.ee_error], dtype=float), floor)
        top.plot(res.t, values, "o", color=colour, ms=3.5, mfc="none",
                 label=f"{p}: re-synchronised error (h = {res.horizon_s:g} s)")  # fmt: skip
        finite = values[np.isfinite(values)]
        if finite.size:
            low = max(finite.min(), floor)  # one value (a short run, one re-sync): a decade above it
            bins = np.geomspace(low, max(finite.max(), low * 10), 25)
            bottom.hist(finite, bins=bins, color=colour, alpha=0.55, label=p)
    top.axhline(LARGE_ERROR, color="0.4", lw=0.7, ls="--", label=f"large deviation ({LARGE_ERROR:g} m)")
    top.set_yscale("log")
    top.set_xlabel("t [s]")
    top.set_ylabel("end-effector error [m]")
    top.set_title("MuJoCo against the ODE model: end-effector error")
    # outside, to the right: the seven entries cover every corner of the data
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    bottom.set_xscale("log")
    bottom.set_xlabel("re-synchronised end-effector error [m]")
    bottom.set_ylabel("count")
    if bottom.patches:  # a run too short for a re-synchronisation has no distribution
        bottom.legend(loc="upper right")
    return fig


def lyapunov_figure(fidelity: Fidelity, ode_run: Run, mj_runs: Mapping[str, Run]) -> Figure:
    """L(t) of every run (log axis); Theorem 1 makes the ODE's non-increasing."""
    fig = Figure(figsize=(7.5, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for key, label, run in _runs(ode_run, mj_runs):
        ax.plot(run.t, run.L, color=_colour(key), lw=1.1, label=label)
    if all(np.any(np.isfinite(run.L) & (run.L > 0)) for _, _, run in _runs(ode_run, mj_runs)):
        ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("L [m²]")
    ax.set_title("Lyapunov function along each run")
    ax.legend(loc="upper right")
    return fig


def speeds_controls_figure(fidelity: Fidelity, ode_run: Run, mj_runs: Mapping[str, Run]) -> Figure:
    """v0, ω0 and the controls u1..u_{n+2} of every run overlaid; control axes are clipped to
    the range after the first TRANSIENT_S seconds (the δ = 500 start dwarfs the rest). Runs of
    another model are drawn in the paper's layout (the car: ω0 its yaw rate v0 tan φ/ℓ0)."""
    n = ode_run.scenario.n
    ode_run = paper_layout(ode_run)
    mj_runs = {key: paper_layout(run) for key, run in mj_runs.items()}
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
            ax.plot(run.t, values, color=_colour(key), lw=0.9, label=label)
            later.append(values[(run.t >= TRANSIENT_S) & np.isfinite(values)])
        _clip_axis(ax, np.concatenate(later), clip)
        ax.set_ylabel(ylabel)
    axes[0].legend(loc="upper right", ncol=len(mj_runs) + 1)
    axes[-1].set_xlabel("t [s]")
    # one line per run: on one line the title ran past both edges of the figure
    fig.suptitle(
        "Speeds and controls\n" + "\n".join(describe_run(run) for _, _, run in _runs(ode_run, mj_runs))
    )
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


def fidelity_markdown(fidelity: Fidelity, figures: Sequence[Path]) -> str:
    """The short report: a metric table per platform, then each platform's large deviations
    with the causes their numbers point to, then the figures."""
    ode, sc = fidelity.ode, fidelity.scenario
    lines = [
        "# Physics fidelity: MuJoCo against the ideal ODE model", "",
        *(f"- {verdict_line(p, res)}" for p, res in fidelity.platforms.items()), "",
        f"Scenario: n = {sc['n_links']}, obstacle seed {sc['random_seed']}, target "
        f"{_xy(sc['target_center'])} (radius {sc['target_radius']:g} m). "
        f"ODE: {ode.outcome} at t = {ode.t_final:.2f} s ({ode.message}).", "",
        _metric_table(fidelity.platforms), "",
    ]  # fmt: skip
    for platform, res in fidelity.platforms.items():
        lines += _platform_section(platform, res, fidelity.runs[platform].message) + [""]
    lines += ["## Figures", ""] + [f"- [{f.as_posix()}]({f.as_posix()})" for f in figures] + [""]
    lines += ["Metric definitions: `mm_mujoco/fidelity/measure.py` and `mm_mujoco/fidelity/metrics.py` "
              "(module docstrings); raw numbers and verdicts in `fidelity.json`."]  # fmt: skip
    return "\n".join(lines) + "\n"


def verdict_line(platform: str, res: PlatformFidelity) -> str:
    """One line a reader takes in at once: outcome, path, timing and where a lag came from, e.g.
    "**wheeled**: same outcome (reached), follows the ideal path within 0.08 m, 0.39 s behind after
    the start-up saturation (t = 0.0–0.5 s)"."""
    o, kind = res.outcome, res.judgement.space_time
    parts = [
        f"same outcome ({o.mujoco})" if o.agree else f"DIFFERENT outcome: ODE {o.ode}, MuJoCo {o.mujoco}"
    ]
    if kind == "agree":
        parts.append(f"agrees with the ideal run in space and time (within {length(res.ee_error.max)})")
    else:
        verb = "follows the ideal path within" if kind == "time_lag" else "leaves the ideal path by up to"
        parts.append(f"{verb} {length(res.path.ee.frechet)}")
        lag = res.lag.median_s
        if lag is not None and abs(lag) >= 0.01:
            parts.append(f"{abs(lag):.2f} s {'behind' if lag > 0 else 'ahead'}{_lag_origin(res)}")
    return f"**{platform}**: " + ", ".join(parts)


def _lag_origin(res: PlatformFidelity) -> str:
    """' after the start-up saturation (t = 0.0–0.5 s)': the first run of large local model error."""
    if not res.resync.origins:
        return ""
    first = res.resync.origins[0]
    cause = first.causes[0].cause if first.causes else "a local model error"
    start = "start-up " if first.t_start < 1.0 and first.causes else ""
    return f" after the {start}{cause} (t = {first.t_start:.1f}–{first.t_end:.1f} s)"


def _xy(v: Sequence[float]) -> str:
    return f"({v[0]:.2f}, {v[1]:.2f})"


def _slash(*values: Any) -> str:
    return " / ".join(fmt(v) for v in values)


_TABLE_ROWS: tuple[tuple[str, Callable[[PlatformFidelity], str]], ...] = (
    ("outcome (MuJoCo / agrees)", lambda r: f"{r.outcome.mujoco} / {'yes' if r.outcome.agree else 'no'}"),
    ("arrival time ODE / MuJoCo [s]", lambda r: f"{fmt(r.timing.arrival_time.ode, 4)} / "
     f"{fmt(r.timing.arrival_time.mujoco, 4)}"),
    ("arrival-time ratio", lambda r: fmt(r.timing.arrival_time_ratio, 4)),
    ("ee error RMS / max / end [m]", lambda r: _slash(r.ee_error.rms, r.ee_error.max, r.ee_error.end)),
    ("overlap compared [s]", lambda r: fmt(r.ee_error.t_overlap, 4)),
    ("platform error RMS / max [m]", lambda r: _slash(r.platform_error.rms, r.platform_error.max)),
    ("heading error RMS / max [rad]", lambda r: _slash(r.heading_error.rms, r.heading_error.max)),
    ("ee path Fréchet / Hausdorff [m]", lambda r: _slash(r.path.ee.frechet, r.path.ee.hausdorff)),
    ("platform path Fréchet / Hausdorff [m]",
     lambda r: _slash(r.path.platform.frechet, r.path.platform.hausdorff)),
    ("final-position difference ee / platform [m]",
     lambda r: _slash(r.final_position_difference.ee, r.final_position_difference.platform)),
    ("lag along the path, median [s]", lambda r: fmt(r.lag.median_s)),
    ("distance to the ODE path median / max [m]",
     lambda r: _slash(r.lag.off_path_median_m, r.lag.off_path_max_m)),
    ("re-synchronised ee error median / p90 / max [m]", lambda r: _slash(
        r.resync.stats["ee"].median, r.resync.stats["ee"].p90, r.resync.stats["ee"].max)),
    ("L initial / final, ODE", lambda r: _slash(r.lyapunov.ode.initial, r.lyapunov.ode.final)),
    ("L initial / final, MuJoCo", lambda r: _slash(r.lyapunov.mujoco.initial, r.lyapunov.mujoco.final)),
    ("time L rises, MuJoCo", lambda r: pct(r.lyapunov.mujoco.rise_time_fraction)),
    *((f"min {fam} ODE / MuJoCo",
       lambda r, fam=fam: _slash(r.min_avoidance[fam].ode, r.min_avoidance[fam].mujoco)) for fam in FAMILIES),
    ("steering beyond φ_max: ODE / MuJoCo commanded",
     lambda r: f"{pct(r.steering_beyond_fraction.ode)} / {pct(r.steering_beyond_fraction.mujoco)}"),
    ("lateral slip max / RMS [m/s]",
     lambda r: _slash(r.physics.lateral_slip_max, r.physics.lateral_slip_rms)),
    ("actuator saturation (time)", lambda r: pct(r.physics.saturation_fraction)),
    ("samples with contact", lambda r: fmt(r.physics.contact_samples)),
)  # fmt: skip


def _metric_table(platforms: Mapping[str, PlatformFidelity]) -> str:
    names = list(platforms)
    rows = ["| metric | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for label, cell in _TABLE_ROWS:
        rows.append(f"| {label} | " + " | ".join(cell(platforms[p]) for p in names) + " |")
    return "\n".join(rows)


def _platform_section(platform: str, res: PlatformFidelity, message: str) -> list[str]:
    out = [f"## {platform}: where and why", ""]
    out.append(_outcome_sentence(res, message))
    out.append(_timing_sentence(res))
    out.append(_resync_sentence(res))
    out += _origin_lines(res.resync.origins)
    episodes = res.episodes
    if not episodes:
        return out + ["", f"No large deviation: the time-aligned end-effector error stays below "
                      f"{LARGE_ERROR:g} m (max {length(res.ee_error.max)})."]  # fmt: skip
    out += [
        "",
        f"Large deviations (time-aligned end-effector error > {LARGE_ERROR:g} "
        f"m; {_shown(len(episodes), res.episode_count)}, numbered {platform[0]}1… in "
        "`figures/paths.png`):",
        "",
    ]
    for j, ep in enumerate(episodes, start=1):
        out.append(_episode_line(platform[0], j, ep, carried=j in res.judgement.carried_over))
    tally = res.judgement.cause_tally
    if tally:
        out += ["", "Causes, by the total duration of the episodes they explain: "
                + ", ".join(f"{c.cause} {c.seconds:.1f} s" for c in tally) + "."]  # fmt: skip
    return out


def _shown(shown: int, total: int) -> str:
    if shown == total:
        return "the only one" if total == 1 else f"all {total}"
    return f"the {shown} largest of {total}"


def _outcome_sentence(res: PlatformFidelity, message: str) -> str:
    o = res.outcome
    verdict = "agree" if o.agree else "DISAGREE"
    detail = f" ({message})" if message else ""
    return f"Outcomes {verdict}: ODE {o.ode}, MuJoCo {o.mujoco}{detail}."


_SPACE_TIME = {
    "agree": f": both within {LARGE_ERROR:g} m, the runs agree in space and in time.",
    "time_lag": ": the paths are closer than the timing, so much of the aligned error is "
    "a time lag (median {lag} along the path).",
    "paths_differ": ": the paths themselves differ (median lag along the path {lag}).",
}


def _timing_sentence(res: PlatformFidelity) -> str:
    """Is the time-aligned error a different path or the same path at a different time?"""
    lag, worst = res.lag.median_s, res.lag
    lag_text = "n/a" if lag is None else f"{lag:+.2f} s"
    text = (f"End-effector path Fréchet distance {length(res.path.ee.frechet)} (furthest from the ODE path, "
            f"{length(worst.off_path_max_m)}, at t = {worst.off_path_max_t:.1f} s near "
            f"{_xy(worst.off_path_max_xy)}) against a time-aligned max of {length(res.ee_error.max)} "
            f"(RMS {length(res.ee_error.rms)})")  # fmt: skip
    return text + _SPACE_TIME[res.judgement.space_time].format(lag=lag_text)


def _resync_sentence(res: PlatformFidelity) -> str:
    """Where the local model error is large, and whether the aligned error is accumulated."""
    r, judgement = res.resync, res.judgement
    stats = r.stats["ee"]
    if stats.median is None:
        return "No re-synchronised error (the MuJoCo run is shorter than the horizon)."
    text = (
        f"Re-synchronised over h = {r.horizon_s:g} s from {r.count} states: model error "
        f"median {length(stats.median)}, p90 {length(stats.p90)}, max {length(stats.max)}"
    )
    if r.skipped_outside_domain:
        text += f" ({r.skipped_outside_domain} states outside the model's domain skipped)"
    large = judgement.resync_above_large_t
    if large:
        shown = ", ".join(f"{t:.1f}" for t in large[:5]) + (" …" if len(large) > 5 else "")
        text += f"; above {LARGE_ERROR:g} m at t = {shown} s ({len(large)} of {r.count} points)"
    if judgement.accumulated:
        return text + (
            f". The time-aligned RMS is {times(judgement.accumulated_ratio)} the median: the deviation "
            f"is mostly carried over from where it arose, not produced all along."
        )
    return text + "."


def _causes_text(causes: Sequence[Any]) -> str:
    return "; ".join(f"*{c.cause}*: {c.text}" for c in causes)


def _origin_lines(origins: Sequence[Origin]) -> list[str]:
    """One bullet per run of re-synchronisation points with large local model error, with the
    causes found in their windows."""
    if not origins:
        return []
    out = ["", f"Where the local model error exceeds {LARGE_ERROR:g} m:", ""]
    for o in origins:
        points = f"{o.points} point{'s' if o.points > 1 else ''}"
        head = (f"- t = {o.t_start:.1f}–{o.t_end:.1f} s ({points}, re-synchronised error up "
                f"to {length(o.resync_ee_max)})")  # fmt: skip
        causes = _causes_text(o.causes)
        out.append(f"{head}: {causes}." if causes else f"{head}: no indicator crosses its threshold.")
    return out


def _episode_line(prefix: str, j: int, ep: Episode, carried: bool) -> str:
    head = (
        f"{j}. **{prefix}{j}** t = {ep.t_start:.1f}–{ep.t_end:.1f} s, peak "
        f"{ep.peak_error:.2f} m at t = {ep.t_peak:.1f} s near {_xy(ep.where)}"
    )
    resync = (
        "no re-synchronisation point in the build-up"
        if ep.resync_ee_max is None
        else f"re-synchronised error in the build-up up to {length(ep.resync_ee_max)}"
    )
    if not carried:
        return f"{head}: {_causes_text(ep.causes)} ({resync})."
    ind = ep.indicators
    return head + (
        f": no indicator crosses its threshold (steering beyond φ_max {pct(ind.turn_fraction)}, "
        f"slip max {length(ind.slip_max)}/s, saturation {pct(ind.saturation_fraction)}, "
        f"off-path {length(ep.off_path_median)} of {length(ep.median_error)}; {resync}): "
        "divergence carried over from earlier."
    )  # fmt: skip
