"""What a tune writes: ``trials.csv``, ``pareto.png``, ``importances.json``, ``best.yaml``, the
held-out batches, ``tune.json``, ``summary.md`` and ``index.html``."""

from __future__ import annotations

import csv
import json
import math
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from mm_mujoco.runs.results import jsonable, write_json
from mm_mujoco.tune.objective import Score
from mm_mujoco.tune.spec import SEED_KEY, TuneSpec
from mm_mujoco.tune.study import BUNDLED_ATTR, optuna_module

HELDOUT, HELDOUT_BUNDLED = "heldout", "heldout_bundled"
BATCH_FILE = "tune_batch.json"  # in a held-out folder: the batch mapping it ran
_FIELDS = (
    "number",
    "state",
    "bundled",
    "feasible",
    "arrival_rate",
    "median_time",
    "runs",
    "reached",
    "failures",
    "duration_s",
)


# ---------------------------------------------------------------------------------------------
# the trials
# ---------------------------------------------------------------------------------------------


def trial_rows(study: Any, spec: TuneSpec) -> list[dict[str, Any]]:
    """One row per trial (every state), the searched values as ``param.<key>`` columns."""
    rows = []
    for trial in study.get_trials(deepcopy=False):
        attrs = trial.user_attrs
        duration = trial.duration.total_seconds() if trial.duration is not None else None
        rows.append(
            {
                "number": trial.number,
                "state": trial.state.name.lower(),
                "bundled": bool(attrs.get(BUNDLED_ATTR)),
                "feasible": attrs.get("failures") == 0 if "failures" in attrs else None,
                "arrival_rate": attrs.get("arrival_rate"),
                "median_time": attrs.get("median_time"),
                "runs": attrs.get("runs"),
                "reached": attrs.get("reached"),
                "failures": attrs.get("failures"),
                "duration_s": duration,
                **{f"param.{p.key}": trial.params.get(p.key) for p in spec.params},
            }
        )
    return rows


def write_trials_csv(path: Path, rows: Sequence[Mapping[str, Any]], spec: TuneSpec) -> None:
    fields = [*_FIELDS, *(f"param.{p.key}" for p in spec.params)]
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows({k: ("" if row.get(k) is None else row[k]) for k in fields} for row in rows)


def _complete(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [r for r in rows if r["state"] == "complete" and r["arrival_rate"] is not None]


def pareto(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The feasible complete trials no other feasible one beats on both arrival rate (↑) and
    median time (↓), fastest first."""
    feasible = [r for r in _complete(rows) if r["feasible"]]

    def beaten(r: Mapping[str, Any]) -> bool:
        return any(
            o["arrival_rate"] >= r["arrival_rate"]
            and o["median_time"] <= r["median_time"]
            and (o["arrival_rate"], -o["median_time"]) != (r["arrival_rate"], -r["median_time"])
            for o in feasible
        )

    return sorted((r for r in feasible if not beaten(r)), key=lambda r: (r["median_time"], r["number"]))


def choose(rows: Sequence[Mapping[str, Any]], spec: TuneSpec) -> Mapping[str, Any] | None:
    """The chosen trial: the fastest feasible one arriving at ``select.min_rate`` or more, else
    the fastest of those arriving most often; None without a feasible complete trial."""
    feasible = [r for r in _complete(rows) if r["feasible"]]
    if not feasible:
        return None
    good = [r for r in feasible if r["arrival_rate"] >= spec.select_rate]
    if not good:
        top = max(r["arrival_rate"] for r in feasible)
        good = [r for r in feasible if r["arrival_rate"] == top]
    return min(good, key=lambda r: (r["median_time"], r["number"]))


def params_of(row: Mapping[str, Any], spec: TuneSpec) -> dict[str, Any]:
    return {p.key: row[f"param.{p.key}"] for p in spec.params}


# ---------------------------------------------------------------------------------------------
# figures and importances
# ---------------------------------------------------------------------------------------------


def pareto_figure(path: Path, rows: Sequence[Mapping[str, Any]], chosen: Mapping[str, Any] | None) -> None:
    """Arrival rate against median time to target: every complete trial, the front, the bundled
    settings and the chosen trial marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = _complete(rows)
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    styles: tuple[tuple[bool, dict[str, Any]], ...] = (
        (True, {"c": "tab:blue", "marker": "o", "label": "feasible trial"}),
        (False, {"c": "tab:red", "marker": "x", "label": "a failed run (infeasible)"}),
    )
    for feasible, style in styles:
        pts = [r for r in done if bool(r["feasible"]) == feasible]
        if pts:
            ax.scatter([r["median_time"] for r in pts], [r["arrival_rate"] for r in pts], alpha=0.6, **style)
    front = pareto(rows)
    if front:
        ax.step(
            [r["median_time"] for r in front],
            [r["arrival_rate"] for r in front],
            where="post",
            c="tab:green",
            label="Pareto front",
        )
    for row, style in (
        (
            next((r for r in done if r["bundled"]), None),
            {"marker": "*", "s": 260, "c": "gold", "edgecolors": "k", "label": "bundled settings"},
        ),
        (
            chosen,
            {"marker": "D", "s": 90, "facecolors": "none", "edgecolors": "k", "label": "chosen (best.yaml)"},
        ),
    ):
        if row is not None:
            ax.scatter([row["median_time"]], [row["arrival_rate"]], zorder=5, **dict[str, Any](style))
    ax.set_xlabel("median time to target of the runs that arrived [s]")
    ax.set_ylabel("arrival rate over the training seeds")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"{len(done)} complete trials")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def importances(study: Any, spec: TuneSpec) -> dict[str, Any]:
    """Each objective's parameter importances over the complete trials (Optuna's default
    evaluator, on the objective signed so that low is good), or why they could not be computed."""
    import warnings

    optuna = optuna_module()
    out: dict[str, Any] = {}
    for i, (name, direction) in enumerate(zip(spec.objectives, spec.directions, strict=True)):
        sign = -1.0 if direction == "maximize" else 1.0
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # few trials: the evaluator warns that it can tell little
                values = optuna.importance.get_param_importances(
                    study, target=lambda t, i=i, s=sign: s * t.values[i]
                )
            out[name] = {k: float(v) for k, v in values.items()}
        except (RuntimeError, ValueError, ZeroDivisionError) as exc:
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


# ---------------------------------------------------------------------------------------------
# the chosen configuration and its held-out evaluation
# ---------------------------------------------------------------------------------------------


def write_best(path: Path, spec: TuneSpec, row: Mapping[str, Any]) -> None:
    """``best.yaml``: the base config with the fixed keys and the chosen values, ready to run."""
    values = params_of(row, spec)
    header = [
        f"# Chosen by mm-mujoco tune from {spec.source}: trial {row['number']}, arrival rate "
        f"{row['arrival_rate']:.3f} and median time to target {row['median_time']:.1f} s over "
        f"{row['runs']} training seeds.",
        *(f"#   {k}: {v!r}" for k, v in values.items()),
    ]
    text = yaml.safe_dump(spec.config(values), sort_keys=False, allow_unicode=True)
    path.write_text("\n".join(header) + "\n" + text, encoding="utf-8")


def heldout_batch(spec: TuneSpec, values: Mapping[str, Any]) -> dict[str, Any]:
    """A batch mapping: the config with ``values`` on every held-out seed."""
    run = {
        "backend": spec.backend,
        **({"platform": spec.platform} if spec.platform else {}),
        **({"wall_limit_s": spec.wall_limit_s} if spec.wall_limit_s else {}),
    }
    return {"base": spec.config(values), "sweep": {SEED_KEY: list(spec.heldout)}, "run": run}


def heldout_summary(folder: Path) -> dict[str, Any] | None:
    """Rate, Wilson interval, median time to target and outcome counts of a held-out batch."""
    path = folder / "summary.json"
    if not path.is_file():
        return None
    summary = json.loads(path.read_text())
    return {
        "runs": summary["success"]["runs"],
        "reached": summary["success"]["reached"],
        "rate": summary["success"]["rate"],
        "wilson95": summary["success"]["wilson95"],
        "median_time": summary["time_to_target"]["median"],
        "outcomes": {k: v for k, v in summary["outcomes"].items() if v},
    }


def run_heldout(
    out: Path,
    spec: TuneSpec,
    chosen: Mapping[str, Any],
    bundled: Mapping[str, Any] | None,
    workers: int,
    executor: str,
    address: str | None,
) -> None:
    """The chosen configuration, and the bundled one, as batches over the held-out seeds."""
    from mm_mujoco.batch.runner import run_batch

    jobs = [(HELDOUT, params_of(chosen, spec))] + (
        [(HELDOUT_BUNDLED, bundled)] if bundled is not None else []
    )
    for name, values in jobs:
        folder, batch = out / name, heldout_batch(spec, values)
        mark = folder / BATCH_FILE
        if mark.is_file() and json.loads(mark.read_text()) != jsonable(batch):
            shutil.rmtree(folder)  # another trial is chosen now (or another spec): a fresh batch
        run_batch(
            batch,
            folder,
            workers=workers,
            executor=executor,
            address=address,
            progress=False,
        )
        write_json(mark, batch)


# ---------------------------------------------------------------------------------------------
# tune.json, summary.md, index.html
# ---------------------------------------------------------------------------------------------


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    return str(value)


def summary_markdown(info: Mapping[str, Any]) -> str:
    """The tune at a glance (rendered into index.html)."""
    counts = ", ".join(f"{k} {v}" for k, v in info["trials"].items())
    lines = [
        f"# Tune of {info['source']}",
        "",
        f"- study `{info['study']}` in `{info['storage']}`; sampler {info['sampler']}; trials: {counts}",
        f"- training seeds: {info['train_seeds']}; held-out seeds: {info['heldout_seeds']}",
        f"- backend {info['backend']}" + (f", platform {info['platform']}" if info["platform"] else ""),
        "",
    ]
    for title, key in (("Bundled settings", "bundled"), ("Chosen (best.yaml)", "chosen")):
        row = info.get(key)
        lines.append(f"## {title}")
        if row is None:
            lines += [
                "",
                "none (no feasible complete trial)" if key == "chosen" else "not a trial of this study",
                "",
            ]
            continue
        lines += [
            "",
            f"trial {row['number']}: arrival rate {_fmt(row['arrival_rate'])}, median time "
            f"{_fmt(row['median_time'])} s over {row['runs']} training seeds",
            "",
            "| key | value |",
            "|---|---|",
            *(f"| {k} | {_fmt(v)} |" for k, v in row["params"].items()),
            "",
        ]
    lines += ["## Held-out evaluation", ""]
    held = info.get("heldout") or {}
    if not held:
        lines += ["not run", ""]
    else:
        lines += [
            "| config | runs | reached | rate (95 % Wilson) | median time [s] | outcomes |",
            "|---|---|---|---|---|---|",
        ]
        for name, h in held.items():
            lo, hi = h["wilson95"]
            outcomes = ", ".join(f"{k} {v}" for k, v in h["outcomes"].items())
            lines.append(
                f"| {name} | {h['runs']} | {h['reached']} | {h['rate']:.1%} ({lo:.1%}–{hi:.1%}) | "
                f"{_fmt(h['median_time'])} | {outcomes} |"
            )
        if info.get("median_ratio") is not None:
            lines += ["", f"median time chosen / bundled on the same seeds: {info['median_ratio']:.3f}"]
        lines.append("")
    lines += ["## Parameter importances", ""]
    for name, values in info["importances"].items():
        shown = "; ".join(f"{k} {_fmt(v)}" for k, v in values.items())
        lines.append(f"- {name}: {shown}")
    lines += [
        "",
        "## Pareto front (feasible, complete)",
        "",
        "| trial | arrival rate | median time [s] |",
        "|---|---|---|",
        *(
            f"| {r['number']} | {_fmt(r['arrival_rate'])} | {_fmt(r['median_time'])} |"
            for r in info["pareto"]
        ),
        "",
    ]
    return "\n".join(lines)


def _brief(row: Mapping[str, Any] | None, spec: TuneSpec) -> dict[str, Any] | None:
    if row is None:
        return None
    return {
        "number": row["number"],
        "arrival_rate": row["arrival_rate"],
        "median_time": row["median_time"],
        "runs": row["runs"],
        "params": params_of(row, spec),
    }


def write_outputs(
    out: Path,
    spec: TuneSpec,
    study: Any,
    storage: str,
    heldout: bool,
    workers: int = 1,
    executor: str = "process",
    address: str | None = None,
) -> dict[str, Any]:
    """Every output file from the study as it stands (rewritten whole by each rerun)."""
    from mm_mujoco.report.html import write_index
    from mm_mujoco.tune.study import _public

    rows = trial_rows(study, spec)
    write_trials_csv(out / "trials.csv", rows, spec)
    chosen = choose(rows, spec)
    bundled = next((r for r in _complete(rows) if r["bundled"]), None)
    pareto_figure(out / "pareto.png", rows, chosen)
    if chosen is None:
        (out / "best.yaml").unlink(missing_ok=True)  # a best.yaml of an earlier call no longer holds
    else:
        write_best(out / "best.yaml", spec, chosen)
        if heldout and spec.heldout:
            run_heldout(
                out, spec, chosen, params_of(bundled, spec) if bundled else None, workers, executor, address
            )
    held = {name: s for name in (HELDOUT, HELDOUT_BUNDLED) if (s := heldout_summary(out / name)) is not None}
    ratio = None
    if len(held) == 2 and held[HELDOUT]["median_time"] and held[HELDOUT_BUNDLED]["median_time"]:
        ratio = held[HELDOUT]["median_time"] / held[HELDOUT_BUNDLED]["median_time"]
    states: dict[str, int] = {}
    for row in rows:
        states[row["state"]] = states.get(row["state"], 0) + 1
    info = {
        "source": spec.source,
        "study": study.study_name,
        "storage": _public(storage),
        "sampler": spec.sampler,
        "backend": spec.backend,
        "platform": spec.platform,
        "objectives": list(spec.objectives),
        "train_seeds": _seed_text(spec.train),
        "heldout_seeds": _seed_text(spec.heldout),
        "trials": states,
        "chosen": _brief(chosen, spec),
        "bundled": _brief(bundled, spec),
        "pareto": [
            {"number": r["number"], "arrival_rate": r["arrival_rate"], "median_time": r["median_time"]}
            for r in pareto(rows)
        ],
        "importances": importances(study, spec),
        "heldout": held,
        "median_ratio": ratio,
    }
    write_json(out / "tune.json", info)
    (out / "summary.md").write_text(summary_markdown(info), encoding="utf-8")
    write_index(out)
    return info


def _seed_text(seeds: Sequence[int]) -> str:
    if not seeds:
        return "none"
    if list(seeds) == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}–{seeds[-1]} ({len(seeds)})"
    return ", ".join(map(str, seeds))


__all__ = ["Score", "choose", "pareto", "trial_rows", "write_outputs"]
