"""Batches: sweep expansion, validation before any run, resumable results, failures, Dask."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

import mm_mujoco
from mm_mujoco.batch.report import summarize, wilson_interval
from mm_mujoco.batch.runner import (
    ROW_FILE,
    expand,
    load_batch,
    read_rows,
    run_batch,
    run_task,
    validate,
)
from mm_mujoco.config.load import bundled_config_path
from mm_mujoco.errors import ConfigError, UnknownKeyError
from mm_mujoco.runs.rundir import STAGING

# A tiny scenario: no obstacles, 20 m workspace, 1 s simulated (a run is ~0.1 s of wall time).
TINY = {
    "workspace": {"width": 20.0, "height": 20.0},
    "target": {"center": [15.0, 14.0], "radius": 0.5},
    "obstacles": {"ellipses": [], "rods": []},
    "sim": {"t_max": 1.0},
}
SMALL = {
    "base": TINY,
    "sweep": {"gains.delta": [100.0, 500.0], "initial.v0": [0.5, 1.0]},
    "run": {"backend": "ode", "wall_limit_s": 60},
}


def timing_free(rows):
    """Rows without their wall times (the only field that differs between equal runs)."""
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows]


def write_batch(path: Path, batch: dict) -> Path:
    path.write_text(yaml.safe_dump(batch), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The SMALL batch run uninterrupted on a 2-worker process pool: (out dir, rows)."""
    out = tmp_path_factory.mktemp("reference")
    run_batch(SMALL, out, workers=2, progress=False)
    return out, read_rows(out)


# ---------------------------------------------------------------- runners substituted in tests
# (module-level, so spawned workers and child processes can import them)


def invalid_at_run_time(task):
    """run-0001's scenario fails inside run_task (an exception raised by the run itself)."""
    if task.run_id == "run-0001":
        task = dataclasses.replace(task, base={"robot": {"links": []}})
    return run_task(task)


def crashing_worker(task):
    """run-0001 kills its worker process outright (as a segfault would)."""
    if task.run_id == "run-0001":
        os._exit(7)
    return run_task(task)


def hanging(task):
    """run-0002 never finishes."""
    if task.run_id == "run-0002":
        time.sleep(600)
    return run_task(task)


# ---------------------------------------------------------------- expansion


def test_sweep_is_expanded_as_a_grid_with_the_last_key_fastest():
    batch = {"base": TINY, "sweep": {"gains.delta": [100, 500], "initial.v0": [0.5, 1.0, 1.5]}}
    values = [t.values for t in expand(load_batch(batch))]
    assert values == [{"gains.delta": d, "initial.v0": v} for d in (100, 500) for v in (0.5, 1.0, 1.5)]


def test_zipped_keys_move_together():
    batch = {
        "base": TINY,
        "sweep": {
            "robot.links": [[0.8], [0.8, 0.8]],
            "gains.delta": [100, 500],
            "robot.limits.omega_max": [[1.0], [1.0, 1.0]],
        },
        "zip": [["robot.links", "robot.limits.omega_max"]],
    }
    values = [t.values for t in expand(load_batch(batch))]
    assert [(len(v["robot.links"]), len(v["robot.limits.omega_max"])) for v in values] == [
        (1, 1),
        (1, 1),
        (2, 2),
        (2, 2),
    ]
    assert [v["gains.delta"] for v in values] == [100, 500, 100, 500]


def test_range_expands_as_python_range():
    batch = {"base": TINY, "sweep": {"initial.v0": {"range": [1, 8, 3]}}}
    assert [t.values["initial.v0"] for t in expand(load_batch(batch))] == [1, 4, 7]


def test_run_ids_are_unique_and_sort_in_grid_order():
    batch = {"base": TINY, "sweep": {"initial.v0": {"range": [0, 12]}}}
    ids = [t.run_id for t in expand(load_batch(batch))]
    assert ids == sorted(ids) and len(set(ids)) == 12


def test_base_path_is_relative_to_the_batch_file(tmp_path):
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "tiny.yaml").write_text(yaml.safe_dump(TINY))
    (tmp_path / "batches").mkdir()
    path = write_batch(
        tmp_path / "batches" / "b.yaml", {"base": "../scenarios/tiny.yaml", "sweep": {"initial.v0": [1.0]}}
    )
    assert load_batch(path).base == TINY


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"sweep": {"gains.delt": [1.0]}}, "sweep.gains.delt: value 1.0: gains.delt: unknown key"),
        ({"sweep": {}}, "sweep: empty"),
        ({"sweep": {"gains.delta": []}}, "sweep.gains.delta: empty list"),
        ({"sweep": {"gains.delta": [100.0, -5.0]}}, "sweep.gains.delta: value -5.0: gains.delta"),
        ({"sweep": {"obstacles.ellipses.0.center": [[1, 1]]}}, "sweep.obstacles.ellipses.0.center"),
        ({"sweep": {"gains.delta": {"range": [0.5, 3]}}}, "sweep.gains.delta.range"),
        ({"zip": [["gains.delta", "sim.t_max"]]}, "zip[0]: 'sim.t_max' is not a sweep key"),
        (
            {
                "sweep": {"gains.delta": [1.0, 2.0], "initial.v0": [1.0]},
                "zip": [["gains.delta", "initial.v0"]],
            },
            "zip[0]: the zipped lists differ in length",
        ),
        ({"run": {"backend": "bullet"}}, "run.backend: 'bullet'"),
        ({"run": {"wall_limit_s": 0}}, "run.wall_limit_s"),
        ({"run": {"video": True}}, "run.video: needs run.backend: mujoco"),
        ({"runs": {}}, "runs: unknown key"),
    ],
    ids=[
        "unknown-axis",
        "empty-sweep",
        "empty-axis",
        "bad-value",
        "no-list-item",
        "float-range",
        "zip-unknown",
        "zip-lengths",
        "backend",
        "wall-limit",
        "video-ode",
        "top-level",
    ],
)
def test_bad_batch_input_is_reported_before_any_run(tmp_path, change, fragment):
    batch = {"base": TINY, "sweep": {"gains.delta": [100.0]}, **change}
    with pytest.raises(ConfigError) as info:
        run_batch(batch, tmp_path / "out", workers=1, progress=False)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)
    assert not (tmp_path / "out").exists()


def test_unknown_axis_key_raises_unknown_key_error():
    spec = load_batch({"base": TINY, "sweep": {"gains.delt": [1.0]}})
    with pytest.raises(UnknownKeyError, match="did you mean 'delta'"):
        validate(spec, expand(spec))


def test_a_zip_group_that_fails_only_together_names_both_keys():
    # links of length 2 need 3 initial angles: the zip group is valid, robot.links alone is not
    batch = {
        "base": TINY,
        "sweep": {"robot.links": [[0.8, 0.8]], "initial.theta": [[0.0, 1.0]]},
        "zip": [["robot.links", "initial.theta"]],
    }
    spec = load_batch(batch)
    with pytest.raises(ConfigError, match=r"sweep \(zip robot.links, initial.theta\)"):
        validate(spec, expand(spec))


def test_bundled_batches_expand_and_validate():
    counts = {}
    for name in ("paper_seeds", "links", "ci_small"):
        spec = load_batch(bundled_config_path(f"batch/{name}.yaml"))
        tasks = expand(spec)
        validate(spec, tasks)
        counts[name] = len(tasks)
    assert counts == {"paper_seeds": 100, "links": 50, "ci_small": 6}


# ---------------------------------------------------------------- the summary


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (23, 100)])
def test_wilson_bounds_solve_the_score_equation(k, n):
    """Both bounds p satisfy (p̂ − p)² = z² p(1 − p)/n (Wilson 1927), p̂ = k/n."""
    z = 1.959963984540054
    lo, hi = wilson_interval(k, n)
    for p in (lo, hi):
        assert (k / n - p) ** 2 == pytest.approx(z * z * p * (1 - p) / n, abs=1e-12)
    assert lo <= k / n <= hi


def test_summary_groups_by_non_seed_axes_and_pools_seeds():
    spec = load_batch(
        {"base": TINY, "sweep": {"gains.delta": [100.0, 500.0], "obstacles.random.seed": {"range": [0, 4]}}}
    )
    tasks = expand(spec)
    reached = {"run-0000", "run-0001", "run-0002", "run-0007"}  # 3/4 at δ = 100, 1/4 at δ = 500
    rows = [
        {
            "run_id": t.run_id,
            **t.values,
            "outcome": "reached" if t.run_id in reached else "stalled",
            "t_final": 10.0,
            "final_distance": 0.1,
        }
        for t in tasks
    ]
    summary = summarize(spec, tasks, rows)
    assert [(g["label"], g["reached"], g["runs"]) for g in summary["groups"]] == [
        ("gains.delta=100.0", 3, 4),
        ("gains.delta=500.0", 1, 4),
    ]
    assert summary["success"]["rate"] == 0.5
    assert summary["outcomes"]["stalled"] == 4


# ---------------------------------------------------------------- running


def test_each_run_writes_its_directory_and_one_row(reference):
    out, rows = reference
    assert [r["run_id"] for r in rows] == ["run-0000", "run-0001", "run-0002", "run-0003"]
    for row in rows:
        summary = json.loads((out / "runs" / row["run_id"] / "summary.json").read_text())
        assert (row["outcome"], row["t_final"]) == (summary["outcome"], summary["t_final"])
        assert (out / "runs" / row["run_id"] / "trajectory.npz").is_file()
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["run_id", "gains.delta", "initial.v0"]
    assert {"outcome", "t_final", "final_distance", "min_W", "min_U", "wall_time_s", "error"} <= set(header)


def test_rows_carry_the_swept_values(reference):
    _, rows = reference
    assert [(r["gains.delta"], r["initial.v0"]) for r in rows] == [
        (100.0, 0.5),
        (100.0, 1.0),
        (500.0, 0.5),
        (500.0, 1.0),
    ]


def test_summary_and_figures_are_written(reference):
    out, rows = reference
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recorded"] == len(rows)
    assert summary["provenance"]["mm_mujoco"] == mm_mujoco.__version__
    assert sum(summary["outcomes"].values()) == len(rows)
    for name in ("success_rate.png", "layouts.png", "distributions.png"):
        assert (out / "figures" / name).stat().st_size > 0
    assert "Success rate" in (out / "summary.md").read_text()


def test_rerunning_a_finished_batch_runs_nothing(reference, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(reference[0], out)
    result = run_batch(SMALL, out, workers=1, progress=False)
    assert (result.executed, result.skipped) == (0, 4)


def test_resume_runs_only_what_is_missing_and_equals_an_uninterrupted_batch(reference, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(reference[0], out)
    missing = {"run-0001", "run-0003"}
    for run_id in missing:
        shutil.rmtree(out / "runs" / run_id)
    kept = [r for r in read_rows(out) if r["run_id"] not in missing]
    (out / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in kept))
    untouched = (out / "runs" / "run-0000" / "trajectory.npz").stat().st_mtime_ns
    result = run_batch(SMALL, out, workers=1, progress=False)
    assert result.executed == 2
    assert (out / "runs" / "run-0000" / "trajectory.npz").stat().st_mtime_ns == untouched
    assert timing_free(read_rows(out)) == timing_free(reference[1])


def test_a_complete_run_directory_without_its_row_is_not_run_again(reference, tmp_path):
    # the batch was killed after a run directory was renamed into place, before its row was logged
    out = tmp_path / "unlogged"
    shutil.copytree(reference[0], out)
    kept = [r for r in read_rows(out) if r["run_id"] != "run-0002"]
    (out / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in kept))
    result = run_batch(SMALL, out, workers=1, progress=False)
    assert result.executed == 0
    assert timing_free(read_rows(out)) == timing_free(reference[1])


def test_a_directory_of_another_batch_is_refused(reference, tmp_path):
    out = tmp_path / "other"
    shutil.copytree(reference[0], out)
    other = {**SMALL, "sweep": {"gains.delta": [100.0, 200.0], "initial.v0": [0.5, 1.0]}}
    with pytest.raises(ConfigError, match="holds results of a different batch"):
        run_batch(other, out, workers=1, progress=False)


def test_a_run_that_raises_is_recorded_as_error_and_the_others_finish(reference, tmp_path):
    run_batch(SMALL, tmp_path, workers=1, progress=False, runner=invalid_at_run_time)
    rows = {r["run_id"]: r for r in read_rows(tmp_path)}
    assert rows["run-0001"]["outcome"] == "error"
    assert "robot.links" in rows["run-0001"]["error"]
    assert not (tmp_path / "runs" / "run-0001").exists()
    others = [rows[k] for k in ("run-0000", "run-0002", "run-0003")]
    assert timing_free(others) == timing_free([r for r in reference[1] if r["run_id"] != "run-0001"])


def test_a_crashed_worker_is_recorded_as_error_and_replaced(tmp_path):
    result = run_batch(SMALL, tmp_path, workers=1, progress=False, runner=crashing_worker)
    rows = {r["run_id"]: r for r in read_rows(tmp_path)}
    assert "exit code 7" in rows["run-0001"]["error"]
    assert result.outcomes.get("error") == 1 and len(rows) == 4


def test_a_run_over_its_wall_limit_is_killed_as_timeout_wall(tmp_path):
    batch = {**SMALL, "run": {"backend": "ode", "wall_limit_s": 2}}
    run_batch(batch, tmp_path, workers=2, progress=False, runner=hanging)
    rows = {r["run_id"]: r for r in read_rows(tmp_path)}
    assert rows["run-0002"]["outcome"] == "timeout_wall"
    assert "wall-clock limit of 2 s" in rows["run-0002"]["error"]
    # the others may meet the 2 s limit too on a loaded machine; none is an error
    assert all(rows[k]["outcome"] != "error" for k in ("run-0000", "run-0001", "run-0003"))
    assert not [p for p in (tmp_path / "runs").iterdir() if p.name.startswith(".")]  # no stage, no lock


def _wait_for(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


@pytest.mark.slow
@pytest.mark.e2e
def test_sigkill_mid_run_leaves_no_partial_run_counted_as_done(reference, tmp_path):
    # per-run figures make each run spend seconds between its first file and its rename
    path = write_batch(tmp_path / "b.yaml", {**SMALL, "run": {"backend": "ode", "figures": True}})
    out = tmp_path / "out"
    call = f"run_batch({str(path)!r}, {str(out)!r}, workers=1, progress=False)"
    code = f"from mm_mujoco.batch.runner import run_batch; {call}"
    proc = subprocess.Popen([sys.executable, "-c", code])
    runs = out / "runs"

    def partial_after_a_finished_run():
        if not read_rows(out):
            return None
        return [p for p in runs.glob(f".*{STAGING}*") if (p / "trajectory.npz").is_file()]

    try:
        partial = _wait_for(partial_after_a_finished_run, 120, "a run in progress after a finished one")
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(1.5)  # the orphaned worker notices its parent died and exits
    done_before = {r["run_id"] for r in read_rows(out)}
    assert partial[0].name[1:].split(STAGING)[0] not in done_before
    finished_dirs = [p for p in runs.iterdir() if not p.name.startswith(".")]
    assert all((p / ROW_FILE).is_file() and (p / "summary.json").is_file() for p in finished_dirs)

    result = run_batch(path, out, workers=1, progress=False)
    assert result.executed == 4 - len({p.name for p in finished_dirs} | done_before)
    assert timing_free(read_rows(out)) == timing_free(reference[1])
    assert not [p for p in runs.iterdir() if p.name.startswith(".")]


@pytest.mark.slow
def test_dask_executor_gives_the_same_rows_as_the_process_pool(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        # no wall limit: the runs execute in the Dask workers themselves
        batch = {**SMALL, "run": {"backend": "ode"}}
        run_batch(batch, tmp_path, executor="dask", address=cluster.scheduler_address, progress=False)
    assert timing_free(read_rows(tmp_path)) == timing_free(reference[1])


@pytest.mark.slow
def test_dask_executor_kills_a_run_over_its_wall_limit(tmp_path):
    """No wall-clock race: the run to kill never finishes (so it is over any limit on any
    machine), and the runs that must pass finish a 1 s simulation under a 600 s limit."""
    distributed = pytest.importorskip("distributed")
    tight = {
        **SMALL,
        "sweep": {"gains.delta": [100.0], "initial.v0": [0.5, 1.0, 1.5]},
        "run": {"backend": "ode", "wall_limit_s": 1},
    }
    loose = {
        **SMALL,
        "sweep": {"gains.delta": [100.0], "initial.v0": [0.5, 1.0]},
        "run": {"backend": "ode", "wall_limit_s": 600},
    }
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        run_batch(
            tight,
            tmp_path / "tight",
            executor="dask",
            address=cluster.scheduler_address,
            progress=False,
            runner=hanging,
        )
        run_batch(
            loose, tmp_path / "loose", executor="dask", address=cluster.scheduler_address, progress=False
        )
    assert read_rows(tmp_path / "tight")[2]["outcome"] == "timeout_wall"  # whatever runs 0-1 did
    rows = read_rows(tmp_path / "loose")  # both went through a child process each
    assert [r["outcome"] in ("error", "timeout_wall") for r in rows] == [False, False]
    assert all(r["t_final"] == 1.0 for r in rows)


@pytest.mark.slow
@pytest.mark.e2e
def test_bundled_ci_batch_runs_end_to_end(tmp_path):
    result = run_batch(bundled_config_path("batch/ci_small.yaml"), tmp_path, workers=2, progress=False)
    assert result.total == 6 and result.failed == 0
    assert sum(result.outcomes.values()) == 6
    assert math.isfinite(result.success_rate)


def test_a_row_with_non_finite_numbers_is_recorded_with_nulls(tmp_path):
    """A diverged run's NaN distance must not stop the batch from recording its row."""
    from mm_mujoco.batch.runner import _append_row

    _append_row(
        tmp_path / "results.jsonl",
        {"run_id": "run-0000", "outcome": "diverged", "final_distance": float("nan")},
    )
    assert read_rows(tmp_path) == [{"run_id": "run-0000", "outcome": "diverged", "final_distance": None}]
