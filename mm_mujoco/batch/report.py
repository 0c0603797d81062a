"""A batch's summary (success rate per group with 95 % Wilson intervals, outcome counts,
distributions) and its figures, from the rows of ``results.jsonl``.

Groups are the combinations of swept values, leaving out the replicate axes: an axis whose keys
all end in ``seed`` (``obstacles.random.seed``) draws replicates of the same setting, so the 100
seeds of ``paper_seeds.yaml`` form one group. The success rate is reached / recorded runs (runs
recorded as ``error`` or ``timeout_wall`` count as not reached).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

from mm_mujoco import outcomes
from mm_mujoco.api import load_run
from mm_mujoco.batch.spec import Axis, BatchRow, BatchSpec, Task, as_row
from mm_mujoco.runs.provenance import provenance
from mm_mujoco.runs.results import write_json

ALL_OUTCOMES = tuple(str(o) for o in outcomes.ALL_OUTCOMES)
LAYOUT_PANELS = 100  # the layout grid shows the first runs up to this many


def wilson_interval(successes: int, trials: int) -> tuple[float, float]:
    """The 95 % Wilson score interval for a binomial proportion (Wilson 1927); (0, 1) for N = 0."""
    if trials == 0:
        return 0.0, 1.0
    ci = binomtest(successes, trials).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def is_replicate(axis: Axis) -> bool:
    """A seed axis: its values are replicates, not settings to compare."""
    return all(key.rsplit(".", 1)[-1] == "seed" for key in axis.keys)


def group_keys(spec: BatchSpec) -> list[str]:
    """The swept keys that define groups: every key of the non-replicate axes but seeds."""
    return [
        k for axis in spec.axes if not is_replicate(axis) for k in axis.keys if k.rsplit(".", 1)[-1] != "seed"
    ]


def _label(values: Mapping[str, Any], spec: BatchSpec) -> str:
    """The group's label: the first group key of each axis (zipped keys move with it)."""
    parts = []
    for axis in spec.axes:
        keys = [k for k in axis.keys if k in values]
        if keys and not is_replicate(axis):
            parts.append(f"{keys[0]}={json.dumps(values[keys[0]])}")
    return "; ".join(parts) or "all runs"


def _rate(rows: Sequence[BatchRow]) -> dict[str, Any]:
    reached = sum(row.reached for row in rows)
    lo, hi = wilson_interval(reached, len(rows))
    return {
        "runs": len(rows),
        "reached": reached,
        "rate": reached / len(rows) if rows else 0.0,
        "wilson95": [lo, hi],
    }


def _outcome_counts(rows: Sequence[BatchRow]) -> dict[str, int]:
    counts = Counter(str(row.outcome) for row in rows)
    return {o: counts.get(o, 0) for o in ALL_OUTCOMES} | {
        o: c for o, c in counts.items() if o not in ALL_OUTCOMES
    }


def distribution(values: Sequence[float | None]) -> dict[str, float | int | None]:
    """count, mean and the five-number summary (min, quartiles, max) of the finite values; None
    when there are none."""
    data = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    names = ("mean", "min", "p25", "median", "p75", "max")
    if data.size == 0:
        return {"count": 0, **dict.fromkeys(names)}
    q = np.percentile(data, [0, 25, 50, 75, 100])
    return {
        "count": int(data.size),
        "mean": float(data.mean()),
        "min": float(q[0]),
        "p25": float(q[1]),
        "median": float(q[2]),
        "p75": float(q[3]),
        "max": float(q[4]),
    }


def summarize(
    spec: BatchSpec, tasks: Sequence[Task], rows: Sequence[BatchRow | Mapping[str, Any]]
) -> dict[str, Any]:
    """The batch summary (what summary.json holds); rows as BatchRow or as read from results.jsonl."""
    rows = [as_row(row) for row in rows]
    keys = group_keys(spec)
    groups: dict[str, list[BatchRow]] = {}
    values_of: dict[str, dict[str, Any]] = {}
    for task in tasks:  # group order = grid order
        label = _label(task.values, spec)
        groups.setdefault(label, [])
        values_of.setdefault(label, {k: task.values[k] for k in keys})
    by_id = {task.run_id: _label(task.values, spec) for task in tasks}
    for row in rows:
        groups[by_id[row.run_id]].append(row)
    return {
        "source": spec.source,
        "backend": spec.options.backend,
        "runs": len(tasks),
        "recorded": len(rows),
        "success": _rate(rows),
        "outcomes": _outcome_counts(rows),
        "group_keys": keys,
        "replicate_keys": [k for axis in spec.axes if is_replicate(axis) for k in axis.keys],
        "groups": [
            {
                "label": label,
                "values": values_of[label],
                **_rate(members),
                "outcomes": _outcome_counts(members),
            }
            for label, members in groups.items()
        ],
        "final_distance": distribution([r.final_distance for r in rows]),
        "time_to_target": distribution([r.t_final for r in rows if r.reached]),
        "rates_vs": rates_vs(spec, groups, values_of),
    }


# ---------------------------------------------------------------------------------------------
# rates against the one swept setting
# ---------------------------------------------------------------------------------------------


def swept_axis(spec: BatchSpec) -> str | None:
    """The one key a batch sweeps besides its seeds (one axis of one key, two values or more),
    or None."""
    axes = [axis for axis in spec.axes if not is_replicate(axis)]
    if len(axes) != 1 or len(axes[0].keys) != 1 or len(axes[0].values) < 2:
        return None
    return axes[0].keys[0]


def _leaves(value: Any, path: str = "") -> dict[str, float]:
    """The numeric leaves of a swept value by dotted path; a list of numbers counts as one leaf,
    its mean (a ``[min, max]`` range: the midpoint)."""
    if isinstance(value, bool):
        return {}
    if isinstance(value, (int, float)):
        return {path: float(value)}
    if isinstance(value, list) and value and all(_leaves(v) == {"": float(v)} for v in value):
        return {path: float(np.mean(value))}
    if isinstance(value, Mapping):
        return {
            k: v for key, item in value.items() for k, v in _leaves(item, f"{path}.{key}".lstrip(".")).items()
        }
    return {}


def sweep_positions(values: Sequence[Any]) -> tuple[list[float], str] | None:
    """Numbers for the values of one swept key and what they are: the value itself, or the one
    numeric leaf that varies (``speed`` of ``{fraction: 0.25, speed: [v, v]}``); None when the
    values have no such number (the figure then places them in grid order)."""
    leaves = [_leaves(v) for v in values]
    common = set(leaves[0]).intersection(*leaves[1:])
    varying = sorted(k for k in common if len({leaf[k] for leaf in leaves}) > 1)
    if len(varying) != 1:
        return None
    return [leaf[varying[0]] for leaf in leaves], varying[0]


def rates_vs(
    spec: BatchSpec, groups: Mapping[str, Sequence[BatchRow]], values_of: Mapping[str, Mapping[str, Any]]
) -> dict[str, Any] | None:
    """The arrival and collision rates (95 % Wilson intervals) per value of the one swept key
    (:func:`swept_axis`), in grid order; None for any other batch."""
    key = swept_axis(spec)
    if key is None:
        return None
    labels = list(groups)
    values = [values_of[label][key] for label in labels]
    placed = sweep_positions(values)
    points = []
    for label, value in zip(labels, values, strict=True):
        members = groups[label]
        collided = sum(str(r.outcome) == outcomes.Outcome.COLLISION for r in members)
        points.append(
            {
                "value": value,
                "runs": len(members),
                "reached": sum(r.reached for r in members),
                "collision": collided,
                "arrival_rate": _rate(members)["rate"],
                "arrival_wilson95": _rate(members)["wilson95"],
                "collision_rate": collided / len(members) if members else 0.0,
                "collision_wilson95": list(wilson_interval(collided, len(members))),
            }
        )
    return {
        "key": key,
        "x": None if placed is None else placed[0],
        "x_label": key if placed is None or not placed[1] else f"{key}.{placed[1]}",
        "points": points,
    }


def rates_file(key: str) -> str:
    """The figure of :func:`rates_vs` for a swept key."""
    return f"rates_vs_{key}.png"


# ---------------------------------------------------------------------------------------------
# summary.md
# ---------------------------------------------------------------------------------------------


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def summary_markdown(summary: Mapping[str, Any]) -> str:
    """summary.md: headline rate, outcome counts, per-group rates, distributions, figures."""
    s = summary["success"]
    lo, hi = s["wilson95"]
    lines = [
        f"# Batch summary: {summary['source']}",
        "",
        f"{summary['recorded']} of {summary['runs']} runs recorded; backend `{summary['backend']}`.",
        "",
        f"**Success rate (reached): {s['reached']}/{s['runs']} = {_pct(s['rate'])}** "
        f"(95 % Wilson interval {_pct(lo)} – {_pct(hi)}).",
        "",
        "## Outcomes",
        "",
        "| outcome | runs | share |",
        "|---|---:|---:|",
    ]
    total = max(summary["recorded"], 1)
    for outcome, count in summary["outcomes"].items():
        lines.append(f"| {outcome} | {count} | {_pct(count / total)} |")
    if summary["group_keys"]:
        lines += [
            "",
            "## Success rate per group",
            "",
            "| group | runs | reached | rate | 95 % Wilson |",
            "|---|---:|---:|---:|---|",
        ]
        for g in summary["groups"]:
            glo, ghi = g["wilson95"]
            lines.append(
                f"| `{g['label']}` | {g['runs']} | {g['reached']} | {_pct(g['rate'])} | "
                f"{_pct(glo)} – {_pct(ghi)} |"
            )
    for key, title in (
        ("final_distance", "Final distance to the target [m] (finished runs)"),
        ("time_to_target", "Time to target [s] (reached runs)"),
    ):
        d = summary[key]
        cells = [str(d["count"])] + [
            "–" if d[k] is None else f"{d[k]:.3g}" for k in ("mean", "min", "p25", "median", "p75", "max")
        ]
        lines += [
            "",
            f"## {title}",
            "",
            "| count | mean | min | 25 % | median | 75 % | max |",
            "|---:|---:|---:|---:|---:|---:|---:|",
            "| " + " | ".join(cells) + " |",
        ]
    figures = ["success_rate.png", "layouts.png", "distributions.png"]
    sweep = summary.get("rates_vs")
    if sweep:
        lines += _rates_markdown(sweep)
        figures.append(rates_file(sweep["key"]))
    lines += ["", "Figures: " + ", ".join(f"`figures/{name}`" for name in figures) + ".", ""]
    return "\n".join(lines)


def _rates_markdown(sweep: Mapping[str, Any]) -> list[str]:
    lines = [
        "",
        f"## Arrival and collision rates against `{sweep['x_label']}`",
        "",
        "| value | runs | reached | arrival rate (95 % Wilson) | collisions | collision rate (95 % Wilson) |",
        "|---|---:|---:|---|---:|---|",
    ]
    for p in sweep["points"]:
        (alo, ahi), (clo, chi) = p["arrival_wilson95"], p["collision_wilson95"]
        lines.append(
            f"| `{json.dumps(p['value'])}` | {p['runs']} | {p['reached']} | {_pct(p['arrival_rate'])} "
            f"({_pct(alo)} – {_pct(ahi)}) | {p['collision']} | {_pct(p['collision_rate'])} "
            f"({_pct(clo)} – {_pct(chi)}) |"
        )
    return lines


# ---------------------------------------------------------------------------------------------
# figures (matplotlib Figure + Agg canvas only, through the plots building blocks)
# ---------------------------------------------------------------------------------------------


def success_rate_figure(summary: Mapping[str, Any]):
    """Bars of the success rate per group (one bar for a batch without groups), Wilson 95 % bars."""
    from matplotlib.figure import Figure

    groups = summary["groups"] if summary["group_keys"] else [{"label": "all runs", **summary["success"]}]
    rates = np.array([g["rate"] for g in groups])
    lo = rates - np.array([g["wilson95"][0] for g in groups])
    hi = np.array([g["wilson95"][1] for g in groups]) - rates
    fig = Figure(figsize=(max(4.0, 0.9 * len(groups) + 2.0), 4.0), layout="constrained")
    ax = fig.add_subplot()
    x = np.arange(len(groups))
    ax.bar(x, rates, color="tab:green", alpha=0.75, yerr=[lo, hi], capsize=4, ecolor="0.2")
    for i, g in enumerate(groups):
        ax.annotate(
            f"{g['reached']}/{g['runs']}",
            (i, min(rates[i] + hi[i], 1.0)),
            xytext=(0, 3),
            textcoords="offset points",
            ha="center",
            fontsize=8,
        )
    ax.set_xticks(
        x,
        [g["label"] for g in groups],
        rotation=30 if len(groups) > 3 else 0,
        ha="right" if len(groups) > 3 else "center",
        fontsize=8,
    )
    ax.set_ylim(0.0, 1.08)
    ax.set_ylabel("success rate (reached)")
    ax.set_title("Success rate per group (95 % Wilson interval)")
    return fig


def rates_figure(sweep: Mapping[str, Any]):
    """The arrival and collision rates against the swept value (:func:`rates_vs`), 95 % Wilson
    intervals as error bars; values without a number are placed in grid order."""
    from matplotlib.figure import Figure

    points = sweep["points"]
    x = np.arange(len(points), dtype=float) if sweep["x"] is None else np.asarray(sweep["x"], dtype=float)
    fig = Figure(figsize=(5.5, 3.6), layout="constrained")
    ax = fig.add_subplot()
    shift = 0.01 * (float(np.ptp(x)) or 1.0)  # the two series side by side, their bars apart
    for side, (name, label, colour) in zip(
        (-shift, shift),
        (
            ("arrival", "arrival (reached)", outcomes.colour(outcomes.Outcome.REACHED)),
            ("collision", "collision", outcomes.colour(outcomes.Outcome.COLLISION)),
        ),
        strict=True,
    ):
        rate = np.array([p[f"{name}_rate"] for p in points])
        lo = rate - np.array([p[f"{name}_wilson95"][0] for p in points])
        hi = np.array([p[f"{name}_wilson95"][1] for p in points]) - rate
        ax.errorbar(x + side, rate, yerr=[lo, hi], fmt="o-", color=colour, capsize=4, label=label)
    if sweep["x"] is None:
        ax.set_xticks(x, [json.dumps(p["value"]) for p in points], rotation=30, ha="right", fontsize=7)
    ax.set_ylim(-0.03, 1.05)
    ax.set_xlabel(sweep["x_label"])
    ax.set_ylabel("share of runs")
    runs = sorted({p["runs"] for p in points})
    ax.set_title(f"Rates against {sweep['key']} ({'/'.join(map(str, runs))} runs each; 95 % Wilson)")
    ax.legend(fontsize=8)
    return fig


def layouts_figure(items: Sequence[tuple[str, str, Any, np.ndarray]], total: int):
    """A grid of final layouts: obstacles, target, end-effector path and final pose per run,
    coloured by outcome. ``items`` are (title, outcome, scenario, states (T, 2n+5)); the title
    names the run by its swept values (:func:`swept_title`)."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from mm_mujoco.report.plots import draw_robot, draw_workspace

    cols = max(1, math.ceil(math.sqrt(len(items))))
    rows = max(1, math.ceil(len(items) / cols))
    fig = Figure(figsize=(1.9 * cols, 1.9 * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat[len(items) :]:
        ax.set_axis_off()
    for ax, (title, outcome, scenario, states) in zip(axes.flat, items, strict=False):
        colour = outcomes.colour(outcome)
        draw_workspace(ax, scenario)
        ax.plot(states[:, 0], states[:, 1], "-", color=colour, lw=0.8)
        draw_robot(ax, scenario, states[-1], discs=False, color=colour)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.set_title(f"{title}\n{outcome}", fontsize=6, color=colour)
        for spine in ax.spines.values():
            spine.set_edgecolor(colour)
            spine.set_linewidth(1.5)
    seen = dict.fromkeys(outcome for _, outcome, _, _ in items)
    handles = [Patch(color=outcomes.colour(o), label=o) for o in seen]
    fig.legend(handles=handles, loc="outside lower center", ncols=max(1, len(handles)), fontsize=8)
    shown = f"first {len(items)} of {total} runs" if len(items) < total else f"{total} runs"
    fig.suptitle(f"Final layouts ({shown}), coloured by outcome", fontsize=10)
    return fig


def distributions_figure(summary: Mapping[str, Any], rows: Sequence[BatchRow]):
    """Histograms of the final distance (finished runs) and of the time to target (reached)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 3.2), layout="constrained")
    left, right = fig.subplots(1, 2)
    dist = [r.final_distance for r in rows if r.final_distance is not None]
    times = [r.t_final for r in rows if r.reached]
    for ax, data, label in (
        (left, dist, "final distance to the target [m]"),
        (right, times, "time to target [s] (reached)"),
    ):
        if data:
            ax.hist(data, bins=min(30, max(5, len(data) // 3)), color="tab:blue", alpha=0.8)
        else:
            ax.text(0.5, 0.5, "no runs", ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    return fig


def _layout_items(out: Path, tasks: Sequence[Task], rows: Sequence[BatchRow]) -> Iterator[tuple]:
    """(run_id, outcome, scenario, states) for the first runs: from the run directory, or, for a
    run without one (error, timeout_wall), the task's scenario at its initial state."""
    from mm_mujoco.config.load import load_scenario

    by_id = {task.run_id: task for task in tasks}
    for row in rows[:LAYOUT_PANELS]:
        run_dir = out / "runs" / row.run_id
        if (run_dir / "trajectory.npz").is_file():
            run = load_run(run_dir)
            scenario, states = run.scenario, run.state
        else:
            task = by_id[row.run_id]
            scenario = load_scenario(task.base, overrides=task.overrides)
            states = np.asarray(scenario.initial_state)[None, :]
        yield swept_title(row), row.outcome, scenario, states


def swept_title(row: BatchRow) -> str:
    """A run named by its swept values, each key by its last part: ``seed 3, delta 2``; the run
    id when nothing was swept."""
    if not row.values:
        return row.run_id
    return ", ".join(f"{key.rsplit('.', 1)[-1]} {_short(value)}" for key, value in row.values.items())


def _short(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def write_report(
    out_dir: str | Path, spec: BatchSpec, tasks: Sequence[Task], rows: Sequence[BatchRow]
) -> dict[str, Any]:
    """Write summary.json, summary.md and figures/ (success_rate, layouts, distributions, and for
    a batch sweeping one key besides its seeds ``rates_vs_<key>.png``)."""
    rows = [as_row(row) for row in rows]
    import matplotlib

    from mm_mujoco.report.plots import save_figure

    out = Path(out_dir)
    summary = summarize(spec, tasks, rows)
    write_json(out / "summary.json", {**summary, "provenance": provenance()})
    (out / "summary.md").write_text(summary_markdown(summary), encoding="utf-8")
    figures = out / "figures"
    figures.mkdir(exist_ok=True)
    with matplotlib.rc_context({"font.size": 8}):
        save_figure(success_rate_figure(summary), figures / "success_rate.png")
        save_figure(distributions_figure(summary, rows), figures / "distributions.png")
        if summary["rates_vs"] is not None:
            save_figure(rates_figure(summary["rates_vs"]), figures / rates_file(summary["rates_vs"]["key"]))
        if rows:
            items = list(_layout_items(out, tasks, rows))
            save_figure(layouts_figure(items, len(rows)), figures / "layouts.png")
    return summary
