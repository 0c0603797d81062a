"""Config-driven scenario batches: sweep expansion, executors (process pool, Dask), resumable results.

A batch YAML has these top-level keys and no others:

- ``base``: a scenario file (relative to the batch file) or an inline scenario mapping;
- ``sweep``: ``{dotted.key: [values...] | {range: [start, stop]} | {range: [start, stop, step]}}``,
  list items addressed by index (``obstacles.ellipses.0.center``), combined as a grid (the last
  key varies fastest);
- ``zip`` (optional): ``[[key, key, ...], ...]``, groups of sweep keys whose lists move together
  (each group is one grid axis);
- ``run`` (optional): ``backend`` (ode | mujoco), ``platform`` (wheeled | ideal), ``video``
  (false, true or a mapping of render options), ``wall_limit_s`` (a run's wall-clock limit [s])
  and ``figures`` (per-run figures; default false: the batch draws its own).

Every expanded scenario is validated before any run starts. The output directory is new, empty
or a batch folder (it holds ``batch.json``): a run folder, a comparison or a folder of other files
is refused before anything is written, with the lock and refusals of a run folder
(:class:`~mm_mujoco.runs.rundir.RunDir`, in place). It holds
``batch.json`` (the expanded batch; resuming into a directory of another batch is refused),
``runs/<run_id>/`` (one run directory per run, as ``mm-mujoco run`` writes it, plus
``batch_row.json``; written under ``runs/.tmp-<run_id>-*`` and renamed when complete),
``results.jsonl`` (one row per finished run, appended as runs finish), ``results.csv`` (the rows in
run order), ``summary.json``, ``summary.md`` and ``figures/``. Running the same command again skips
every run that has a row or a complete run directory.

Parsing lives in :mod:`mm_mujoco.batch.spec`, one run and the executors in
:mod:`mm_mujoco.batch.workers`, the summary and figures in :mod:`mm_mujoco.batch.report`.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mm_mujoco import outcomes
from mm_mujoco.batch.report import write_report
from mm_mujoco.batch.spec import (
    RESULT_FIELDS,
    Axis,
    BatchRow,
    BatchSpec,
    RunOptions,
    Task,
    expand,
    load_batch,
    spec_hash,
    validate,
)
from mm_mujoco.batch.workers import (
    ROW_FILE,
    TMP_PREFIX,
    Runner,
    _remove_tmp,
    _run_dask,
    _run_process_pool,
    child_main,
    dask_task,
    failed_row,
    result_row,
    run_task,
)
from mm_mujoco.config import bounds
from mm_mujoco.errors import ConfigError
from mm_mujoco.outcomes import BATCH_FAILURES
from mm_mujoco.report.html import write_index
from mm_mujoco.runs.results import jsonable, write_json
from mm_mujoco.runs.rundir import BATCH_MARKERS, RunDir, atomic_file, exclusive

FAILED = tuple(str(o) for o in BATCH_FAILURES)  # outcomes of runs that did not finish a simulation


# ---------------------------------------------------------------------------------------------
# the results files
# ---------------------------------------------------------------------------------------------


def read_rows(out_dir: str | Path) -> list[dict[str, Any]]:
    """The rows of ``results.jsonl`` as written (the last one per run id), in run-id order.

    A torn last line (a process killed mid-write) is ignored.
    """
    path = Path(out_dir) / "results.jsonl"
    rows: dict[str, dict[str, Any]] = {}
    if path.is_file():
        for line in path.read_text(encoding="utf-8").splitlines():
            with contextlib.suppress(json.JSONDecodeError):
                row = json.loads(line)
                if isinstance(row, dict) and "run_id" in row:
                    rows[row["run_id"]] = row
    return [rows[k] for k in sorted(rows)]


def _append_row(path: Path, row: BatchRow | Mapping[str, Any]) -> None:
    with path.open("a", encoding="utf-8") as fh:
        payload = row.to_json() if isinstance(row, BatchRow) else row
        fh.write(json.dumps(jsonable(payload), allow_nan=False) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def _finished(out: Path, tasks: Sequence[Task]) -> dict[str, BatchRow]:
    """Rows of runs already finished: recorded in results.jsonl, or a complete run directory
    whose row had not been appended yet (the batch was killed in between: append it now)."""
    rows = {row["run_id"]: BatchRow.from_json(row) for row in read_rows(out)}
    for task in tasks:
        row_file = Path(task.runs_dir) / task.run_id / ROW_FILE
        if task.run_id not in rows and row_file.is_file():
            rows[task.run_id] = BatchRow.from_json(json.loads(row_file.read_text()))
            _append_row(out / "results.jsonl", rows[task.run_id])
    return {t.run_id: rows[t.run_id] for t in tasks if t.run_id in rows}


def write_csv(path: Path, rows: Sequence[BatchRow], keys: Sequence[str]) -> None:
    """``results.csv``: run_id, the swept keys, the result fields (lists as JSON, None empty)."""
    columns = ["run_id", *keys, *RESULT_FIELDS]
    with atomic_file(path) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(columns)
        for row in rows:
            flat = row.to_json()
            writer.writerow([_csv_cell(flat.get(c)) for c in columns])


def _csv_cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return value


BATCH_LOCK = ".batch.lock"


def _locked(out: Path) -> contextlib.AbstractContextManager[None]:
    """One batch process per output directory (the lock dies with its process; the lock file is
    removed when the batch ends)."""
    return exclusive(out / BATCH_LOCK, f"out_dir: {out}", by="batch")


def _folder(out: Path) -> RunDir:
    """The batch folder as a transaction in place: locked beside it as a run folder is (so no
    run, comparison or other batch writes into it meanwhile) and refused unless new, empty or a
    batch folder."""
    return RunDir(
        out, in_place=True, markers=BATCH_MARKERS, kind="batch folder", ignore=(BATCH_LOCK,), by="batch"
    )


def drop_torn_line(path: Path) -> bool:
    """Cut a torn last line (a kill or a full disk mid-append) off ``results.jsonl``.

    Without this the next append is glued onto the fragment and both rows are lost; the run of
    the torn row has no row now, so it runs again. Returns whether a line was dropped.
    """
    if not path.is_file():
        return False
    data = path.read_bytes()
    head, _, last = data.rpartition(b"\n")
    if not last:
        return False
    with path.open("r+b") as fh:
        fh.truncate(len(head) + 1 if head or data.startswith(b"\n") else 0)
        fh.flush()
        os.fsync(fh.fileno())
    return True


def _claim(out: Path, spec: BatchSpec, tasks: Sequence[Task]) -> None:
    """Write batch.json, or check that the directory holds this same batch."""
    digest = spec_hash(spec)
    meta = out / "batch.json"
    if meta.is_file():
        previous = json.loads(meta.read_text()).get("hash")
        if previous != digest:
            raise ConfigError(
                f"out_dir: {out} holds results of a different batch (batch.json hash {previous} ≠ "
                f"{digest}); use another out_dir"
            )
    write_json(
        meta,
        {
            "hash": digest,
            "source": spec.source,
            "runs": len(tasks),
            "keys": list(spec.keys),
            "axes": [list(a.keys) for a in spec.axes],
            "options": asdict(spec.options),
            "base": spec.base,
            "sweep": spec.raw.get("sweep"),
            "zip": spec.raw.get("zip"),
        },
    )


# ---------------------------------------------------------------------------------------------
# the entry point
# ---------------------------------------------------------------------------------------------


@dataclass
class BatchResult:
    """What :func:`run_batch` did: counts over the whole batch and this call's share."""

    out_dir: Path
    total: int
    executed: int  # runs executed by this call
    skipped: int  # runs already finished before this call
    outcomes: dict[str, int]
    success_rate: float  # reached / total
    wilson95: tuple[float, float]
    wall_time_s: float
    worker_start_s: list[float] = field(default_factory=list)  # process pool: spawn+import+warm-up
    kept_failed: int = 0  # error/timeout_wall rows of earlier calls kept (not retried)
    torn_line_dropped: bool = False  # results.jsonl ended in a torn line (its run was redone)

    @property
    def failed(self) -> int:
        """Runs recorded as error or timeout_wall."""
        return sum(self.outcomes.get(o, 0) for o in FAILED)


class _Recorder:
    """Appends each row to results.jsonl as it arrives and drives the progress bar."""

    def __init__(self, out: Path, total: int, done: Mapping[str, BatchRow], progress: bool) -> None:
        from tqdm import tqdm

        self.path = out / "results.jsonl"
        self.failed = sum(outcomes.is_failure(row.outcome) for row in done.values())
        self.reached = sum(row.reached for row in done.values())
        self.executed = 0
        self.bar = tqdm(
            total=total,
            initial=len(done),
            unit="run",
            desc="batch",
            disable=None if progress else True,
            dynamic_ncols=True,
        )
        self.bar.set_postfix(reached=self.reached, failed=self.failed)

    def __call__(self, row: BatchRow) -> None:
        _append_row(self.path, row)
        self.executed += 1
        self.failed += outcomes.is_failure(row.outcome)
        self.reached += row.reached
        self.bar.set_postfix(reached=self.reached, failed=self.failed, refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def execute_tasks(
    tasks: Sequence[Task],
    out_dir: str | Path,
    *,
    workers: int = 1,
    executor: str = "process",
    address: str | None = None,
    progress: bool = True,
    runner: Runner = run_task,
    retry_errors: bool = False,
) -> tuple[int, list[float]]:
    """Run the tasks not yet finished in ``out_dir`` and append their rows to results.jsonl.

    ``runner`` is the function a worker calls per task (a module-level function, so that it can
    be pickled to spawned processes); tests substitute one. ``retry_errors`` runs again the
    tasks recorded as ``error`` or ``timeout_wall`` (their new row supersedes the old one).

    Returns:
        (runs executed by this call, the process-pool workers' start times [s]).
    """
    out = Path(out_dir)
    done = _finished(out, tasks)
    if retry_errors:
        done = {k: row for k, row in done.items() if not outcomes.is_failure(row.outcome)}
    todo = [t for t in tasks if t.run_id not in done]
    recorder = _Recorder(out, len(tasks), done, progress)
    try:
        if executor == "process":
            starts = _run_process_pool(todo, workers, runner, recorder) if todo else []
        elif executor == "dask":
            starts = _run_dask(todo, workers, address, runner, recorder) if todo else []
        else:
            raise ConfigError(f"executor: {executor!r} is not one of process, dask")
    finally:
        recorder.close()
    return recorder.executed, starts


def default_workers() -> int:
    """The CPUs this process may use."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cpus = os.cpu_count() or 1
    return min(cpus, bounds.MAX_WORKERS)


def run_batch(
    batch_path: str | Path | Mapping[str, Any],
    out_dir: str | Path,
    *,
    workers: int | None = None,
    executor: str = "process",
    address: str | None = None,
    progress: bool = True,
    runner: Runner = run_task,
    retry_errors: bool = False,
) -> BatchResult:
    """Run (or resume) a batch into ``out_dir``: ``mm-mujoco batch BATCH.yaml --out DIR``.

    Every scenario is validated first; then each missing run executes on a process pool (spawn)
    or a Dask cluster (``address`` of a running scheduler, or a local cluster). Finally
    results.csv, summary.json, summary.md and figures/ are written from all recorded rows.

    Args:
        batch_path: the batch YAML (or a mapping, whose relative ``base`` starts at the current
            folder).
        out_dir: the batch directory (created; re-use it to resume).
        workers: worker processes (default: the CPUs available).
        executor: ``process`` or ``dask``.
        address: a Dask scheduler address (``tcp://host:8786``); None starts a local cluster.
        progress: show a progress bar (only on a terminal).
        runner: the per-task function (tests substitute one).
        retry_errors: run again the runs recorded as ``error`` or ``timeout_wall``.

    Raises:
        ConfigError: bad batch input, before any run starts (one line naming the axis and value).
    """
    start = time.perf_counter()
    if executor not in ("process", "dask"):
        raise ConfigError(f"executor: {executor!r} is not one of process, dask")
    if workers is not None:
        workers = bounds.workers(workers)
    spec = load_batch(batch_path)
    out = Path(out_dir)
    tasks = expand(spec, out / "runs")
    validate(spec, tasks)
    ids = {t.run_id for t in tasks}
    with _folder(out) as folder, _locked(out):
        _claim(out, spec, tasks)
        (out / "runs").mkdir(exist_ok=True)
        _remove_tmp(out / "runs")  # left by a killed batch: never counted as done
        torn = drop_torn_line(out / "results.jsonl")
        before = {r["run_id"]: r["outcome"] for r in read_rows(out) if r["run_id"] in ids}
        try:
            executed, starts = execute_tasks(
                tasks,
                out,
                workers=workers or default_workers(),
                executor=executor,
                address=address,
                progress=progress,
                runner=runner,
                retry_errors=retry_errors,
            )
        finally:
            rows = [BatchRow.from_json(r) for r in read_rows(out) if r["run_id"] in ids]
            write_csv(out / "results.csv", rows, spec.keys)  # rebuilt from results.jsonl, whole
            _remove_tmp(out / "runs")
        summary = write_report(out, spec, tasks, rows)
        write_index(out)  # index.html: the batch at a glance, linking each run's page
        folder.commit()
    kept = 0 if retry_errors else sum(outcomes.is_failure(o) for o in before.values())
    return BatchResult(
        out_dir=out,
        total=len(tasks),
        executed=executed,
        skipped=len(rows) - executed,
        outcomes=dict(Counter(str(r.outcome) for r in rows)),
        success_rate=summary["success"]["rate"],
        wilson95=tuple(summary["success"]["wilson95"]),
        wall_time_s=time.perf_counter() - start,
        worker_start_s=starts,
        kept_failed=kept,
        torn_line_dropped=torn,
    )


__all__ = [  # what scripts and tests import from here (the workers' names re-exported)
    "ROW_FILE",
    "TMP_PREFIX",
    "Axis",
    "BatchResult",
    "BatchRow",
    "BatchSpec",
    "RunOptions",
    "Task",
    "child_main",
    "dask_task",
    "execute_tasks",
    "failed_row",
    "expand",
    "load_batch",
    "read_rows",
    "result_row",
    "run_batch",
    "run_task",
    "validate",
]
