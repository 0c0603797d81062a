"""Physics fidelity: run the ODE and MuJoCo backends from one scenario, measure, report.

:func:`compare` runs the ODE backend and the MuJoCo backend (per platform variant) from one resolved
scenario into run directories under ``out_dir`` (``ode/``, ``mujoco_<platform>/``), then writes
``fidelity.json`` (:mod:`mm_mujoco.fidelity.measure`: the metrics, their definitions and the verdicts),
``fidelity.md`` and ``figures/`` (:mod:`mm_mujoco.fidelity.report`). :func:`recompare` redoes the
comparison from run directories written earlier; :func:`compare_runs` is one platform's
``fidelity.json`` mapping for two runs in memory.

A comparison folder is a transaction as a run folder is (:class:`~mm_mujoco.runs.rundir.RunDir`): it is
locked, written in a staging folder beside it, and replaces the old folder whole only once every
run and the report are written; a failed or interrupted comparison leaves the old one untouched,
and a non-empty folder that is not a comparison (no scenario.yaml and fidelity.json) is refused.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from mm_mujoco.api import load_run
from mm_mujoco.fidelity import measure as fidelity
from mm_mujoco.fidelity.measure import (
    RESYNC_COUNT,
    RESYNC_HORIZON,
    commanded_speeds,
    platform_centres,
)
from mm_mujoco.fidelity.report import FIGURES, fidelity_figures, fidelity_markdown
from mm_mujoco.fidelity.result import Fidelity
from mm_mujoco.report.html import write_index
from mm_mujoco.runs.progress import run_outcome
from mm_mujoco.runs.provenance import provenance
from mm_mujoco.runs.results import Run, write_json
from mm_mujoco.runs.rundir import COMPARE_MARKERS, RunDir, write_atomic
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim.platforms import get_platform, platform_names

PLATFORMS = platform_names()


def compare_runs(ode_run: Run, mj_run: Run, **options: Any) -> dict[str, Any]:
    """Every fidelity metric of ``mj_run`` against ``ode_run`` as JSON (``fidelity.json``'s
    per-platform mapping); :func:`mm_mujoco.fidelity.measure.measure` gives the typed result."""
    return fidelity.measure(ode_run, mj_run, **options).to_json()


def resynchronised_error(
    run: Run, count: int = RESYNC_COUNT, horizon: float = RESYNC_HORIZON
) -> dict[str, Any]:
    """The re-synchronised model error of ``run`` as JSON (typed: ``fidelity.resynchronised_error``)."""
    return fidelity.resynchronised_error(run, count, horizon).to_json()


def check_platforms(platforms: Sequence[str]) -> tuple[str, ...]:
    """The platform variants to compare; a ConfigError naming ``platform`` if one is unknown."""
    chosen = tuple(platforms)
    if not chosen:
        get_platform("none", "platform")
    for name in chosen:
        get_platform(name, "platform")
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
    run_progress: Callable[[str, float], Callable[[float], None]] | None = None,
    notes: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the ODE and MuJoCo (each platform) backends from ``scenario`` and compare them.

    Writes ``out_dir/scenario.yaml``, the run directories ``ode/`` and ``mujoco_<platform>/``
    (with their own figures when ``run_figures``), then ``fidelity.json``, ``fidelity.md`` and
    ``figures/``, all in one transaction (module doc). Returns the ``fidelity.json`` data.

    ``progress`` is told every run's simulated time; or ``run_progress(name, t_max)`` makes one
    progress callback per run (closed with the run's outcome when it has ``close``, as a
    :class:`~mm_mujoco.runs.progress.Progress` has). ``notes`` is told each step as it starts, in a
    line (the run it starts, with its wall time split once done; the report).

    Raises:
        RunDirError: ``out_dir`` is in use, a file, a non-empty folder that is not a comparison,
            or read-only (before anything is written).
    """
    from mm_mujoco.api import run_into
    from mm_mujoco.config.load import save_scenario

    chosen = check_platforms(platforms)
    with _folder(out_dir) as folder:
        out = folder.stage
        save_scenario(scenario, out / "scenario.yaml")

        note = notes or (lambda text: None)
        names = ["ode", *(f"mujoco_{p}" for p in chosen)]

        def one(name: str, backend: str, platform: str | None = None) -> Run:
            (out / name).mkdir()
            note(f"run {names.index(name) + 1} of {len(names)}: {name}/")
            bar = progress if run_progress is None else run_progress(name, scenario.sim.t_max)
            run = run_into(out / name, scenario, backend, platform, figures=run_figures, progress=bar)
            close = getattr(bar, "close", None)
            if run_progress is not None and close is not None:
                close(run_outcome(run))
            note(f"{name}: {run.outcome} at t = {run.t_final:.1f} s; wall {run.wall_time_s:.2f} s (start-up "
                 f"{run.startup_wall_s:.2f} s, simulation {run.simulation_wall_s:.2f} s)")  # fmt: skip
            return run

        ode_run = one("ode", "ode")
        mj_runs = {p: one(f"mujoco_{p}", "mujoco", p) for p in chosen}
        note("measuring the fidelity, drawing its figures")
        data = write_comparison(ode_run, mj_runs, out, resync_count=resync_count,
                                resync_horizon=resync_horizon)  # fmt: skip
        folder.commit()
    return data


def _folder(out_dir: str | Path, update: bool = False) -> RunDir:
    # recompare needs only the runs: a folder holding an ODE run folder ode/
    markers = ("ode/scenario.yaml", "ode/summary.json") if update else COMPARE_MARKERS
    return RunDir(out_dir, update=update, markers=markers, kind="comparison folder")


def recompare(out_dir: str | Path, **options: Any) -> dict[str, Any]:
    """Redo the comparison from the run directories a :func:`compare` call left in ``out_dir``
    (a transaction too: the folder is replaced whole once the new report is written)."""
    with _folder(out_dir, update=True) as folder:
        out = folder.stage
        mj_runs = {p: load_run(out / f"mujoco_{p}") for p in PLATFORMS if (out / f"mujoco_{p}").is_dir()}
        data = write_comparison(load_run(out / "ode"), mj_runs, out, **options)
        folder.commit()
    return data


def write_comparison(
    ode_run: Run, mj_runs: Mapping[str, Run], out_dir: str | Path, **options: Any
) -> dict[str, Any]:
    """Measure each MuJoCo run against the ODE run; write fidelity.json, fidelity.md, figures/."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = fidelity.measure_all(ode_run, mj_runs, **options)
    data = {**result.to_json(), "provenance": provenance()}
    write_json(out / "fidelity.json", data)
    figures = fidelity_figures(result, ode_run, mj_runs, out / "figures")
    write_atomic(out / "fidelity.md", fidelity_markdown(result, [f.relative_to(out) for f in figures]))
    write_index(out)  # index.html: the verdicts, the report, the figures and each run's page
    return data


__all__ = [
    "FIGURES",
    "PLATFORMS",
    "RESYNC_COUNT",
    "RESYNC_HORIZON",
    "Fidelity",
    "check_platforms",
    "commanded_speeds",
    "compare",
    "compare_runs",
    "platform_centres",
    "recompare",
    "resynchronised_error",
    "write_comparison",
]
