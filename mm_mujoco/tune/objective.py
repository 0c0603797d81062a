"""One trial's evaluation: a batch over the training seeds, rung by rung, scored and pruned.

Each seed is a batch task (:class:`~mm_mujoco.batch.spec.Task`) run by :func:`evaluate_task`
(a simulation kept in memory: no run folder, only its results row). Locally a trial runs its
seeds in its own process (trials run in parallel: :mod:`mm_mujoco.tune.study`), or, under a
``run.wall_limit_s``, in a worker process that process keeps and kills past the limit; on Dask
each rung is one batch on the cluster (:func:`mm_mujoco.batch.execute_tasks`).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mm_mujoco.batch.spec import BatchRow, RunOptions, Task
from mm_mujoco.batch.workers import KeptWorker, failed_row, result_row
from mm_mujoco.outcomes import Outcome
from mm_mujoco.tune.spec import TuneSpec

# outcomes that make a trial infeasible (the Optuna constraint counts them): the robot hit
# something or left its limits, or the run itself failed
FAILURES = (
    Outcome.COLLISION,
    Outcome.CONSTRAINT_VIOLATION,
    Outcome.DIVERGED,
    Outcome.CRAWLED,
    Outcome.ERROR,
    Outcome.TIMEOUT_WALL,
)


def evaluate_task(task: Task) -> BatchRow:
    """Simulate one task in memory; its results row (an exception is an ``error`` row)."""
    from mm_mujoco.api import simulate
    from mm_mujoco.config.load import load_scenario

    start = time.perf_counter()
    try:
        scenario = load_scenario(task.base, overrides=task.overrides)
        run = simulate(scenario, task.options.backend, platform=task.options.platform)
        return result_row(task, run.summary(), time.perf_counter() - start)
    except Exception as exc:  # noqa: BLE001 -- one failed run is a result of the trial
        return failed_row(task, Outcome.ERROR, f"{type(exc).__name__}: {exc}", time.perf_counter() - start)


@dataclass(frozen=True)
class Score:
    """A trial's results over the seeds run so far."""

    runs: int
    reached: int
    failures: int  # runs ending in one of FAILURES
    times: tuple[float, ...]  # time to target of the runs that arrived
    t_max: float  # the median time of a trial in which no run arrived

    @property
    def arrival_rate(self) -> float:
        return self.reached / self.runs if self.runs else 0.0

    @property
    def median_time(self) -> float:
        return float(statistics.median(self.times)) if self.times else self.t_max

    def value(self, objective: str) -> float:
        return self.arrival_rate if objective == "arrival_rate" else self.median_time


def score(rows: Sequence[BatchRow], t_max: float) -> Score:
    """The score of these rows."""
    reached = [r for r in rows if r.reached]
    return Score(
        runs=len(rows),
        reached=len(reached),
        failures=sum(str(r.outcome) in FAILURES for r in rows),
        times=tuple(float(r.t_final) for r in reached if r.t_final is not None),
        t_max=t_max,
    )


def hopeless(spec: TuneSpec, partial: Score) -> bool:
    """Pruned after a rung: a failed run (the trial is infeasible whatever follows), or an arrival
    rate that stays below ``prune.min_rate`` even if every remaining seed arrives."""
    best_possible = (partial.reached + len(spec.train) - partial.runs) / len(spec.train)
    return partial.failures > 0 or best_possible < spec.min_rate


def seed_tasks(
    spec: TuneSpec, values: Mapping[str, Any], seeds: Sequence[int], tag: str, runs_dir: str | Path
) -> list[Task]:
    """The batch tasks of these seeds under the trial's ``values``."""
    options = RunOptions(backend=spec.backend, platform=spec.platform, wall_limit_s=spec.wall_limit_s)
    return [
        Task(
            run_id=f"{tag}-seed{seed}",
            values=spec.overrides(values, seed),
            base=spec.base,
            options=options,
            runs_dir=str(runs_dir),
        )
        for seed in seeds
    ]


def rungs(spec: TuneSpec) -> list[tuple[int, ...]]:
    """The training seeds in the order they run, cut into rungs (one rung when pruning is off)."""
    size = spec.rung or len(spec.train)
    return [spec.train[i : i + size] for i in range(0, len(spec.train), size)]


# stop(rows of the rung so far) → True: leave the rung's remaining seeds unrun
Stop = Callable[[list[BatchRow]], bool]
RungRunner = Callable[[list[Task], Stop | None], list[BatchRow]]


def _one_by_one(run: Callable[[Task], BatchRow], tasks: list[Task], stop: Stop | None) -> list[BatchRow]:
    rows: list[BatchRow] = []
    for task in tasks:
        rows.append(run(task))
        if stop is not None and stop(rows):
            break
    return rows


def in_process(tasks: list[Task], stop: Stop | None = None) -> list[BatchRow]:
    """Run the tasks one after another in this process, until ``stop``."""
    return _one_by_one(evaluate_task, tasks, stop)


def in_worker(worker: KeptWorker) -> RungRunner:
    """Run the tasks one after another in a kept worker process, each killed past its wall limit,
    until ``stop``."""

    def run(tasks: list[Task], stop: Stop | None = None) -> list[BatchRow]:
        return _one_by_one(worker.run, tasks, stop)

    return run


def on_dask(scratch: Path, workers: int, address: str | None) -> RungRunner:
    """Run each rung as one batch on a Dask cluster (rows kept in ``scratch``/results.jsonl); the
    whole rung runs in parallel, so ``stop`` is not consulted."""

    def run(tasks: list[Task], stop: Stop | None = None) -> list[BatchRow]:
        from mm_mujoco.batch.runner import execute_tasks, read_rows

        scratch.mkdir(parents=True, exist_ok=True)
        execute_tasks(
            tasks,
            scratch,
            workers=workers,
            executor="dask",
            address=address,
            progress=False,
            runner=evaluate_task,
        )
        ids = {t.run_id for t in tasks}
        return [BatchRow.from_json(r) for r in read_rows(scratch) if r["run_id"] in ids]

    return run


def _stop(before: list[BatchRow], on_rung: Callable[[Score], bool], t_max: float) -> Stop:
    """``on_rung`` on the rows before this rung and the rung's rows so far."""
    return lambda rung_rows: on_rung(score(before + rung_rows, t_max))


def evaluate(
    spec: TuneSpec,
    values: Mapping[str, Any],
    tag: str,
    t_max: float,
    run_rung: RungRunner = in_process,
    on_rung: Callable[[Score], bool] | None = None,
) -> tuple[Score, list[BatchRow]]:
    """Run the training seeds rung by rung; after each rung ``on_rung(score)`` may stop the trial
    (True: pruned). Returns the score and rows of the seeds run.

    Before the last rung a runner that goes seed by seed (locally) asks ``on_rung`` after each
    run and leaves the rung's remaining seeds unrun once it says True: :func:`hopeless` never
    turns False again as runs are added, so the trials pruned are the same, at the cost of the
    runs up to the one that decided it."""
    rows: list[BatchRow] = []
    for seeds in rungs(spec):
        more = len(rows) + len(seeds) < len(spec.train)
        stop = _stop(list(rows), on_rung, t_max) if on_rung is not None and more else None
        rows += run_rung(seed_tasks(spec, values, seeds, tag, "."), stop)
        partial = score(rows, t_max)
        if on_rung is not None and len(rows) < len(spec.train) and on_rung(partial):
            break
    return score(rows, t_max), rows
