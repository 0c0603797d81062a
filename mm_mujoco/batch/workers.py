"""One run of a batch as a worker executes it (:func:`run_task` and its :class:`BatchRow`), and
the executors that run tasks: a spawned process pool whose workers are killed past a run's wall
limit, a Dask cluster, and a killable child process for Dask runs under a wall limit.
:mod:`mm_mujoco.batch.runner` drives them and keeps the results files.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing as mp
import os
import pickle
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from multiprocessing.connection import wait as wait_connections
from pathlib import Path
from typing import Any, cast

from mm_mujoco.batch.spec import BatchRow, Task
from mm_mujoco.config.load import load_scenario
from mm_mujoco.errors import ConfigError, RunDirError
from mm_mujoco.outcomes import Outcome
from mm_mujoco.runs.results import write_json
from mm_mujoco.runs.rundir import RunDir, remove_leftovers

ROW_FILE = "batch_row.json"
TMP_PREFIX = ".tmp-"
_START_TIMEOUT_S = 120.0  # a child that is not warm by then is reported as an error
_PARENT_POLL_S = 0.5  # how often a worker checks that its batch process is still alive

Runner = Callable[[Task], BatchRow]


# ---------------------------------------------------------------------------------------------
# one run (what a worker executes)
# ---------------------------------------------------------------------------------------------


def run_task(task: Task) -> BatchRow:
    """Run one task into ``runs/<run_id>`` as a :class:`~mm_mujoco.runs.rundir.RunDir` transaction
    (with its ``batch_row.json``); its row.

    A run folder therefore either is complete or does not exist. An exception becomes an
    ``error`` row.
    """
    from mm_mujoco.api import run_into

    start = time.perf_counter()
    final = Path(task.runs_dir) / task.run_id
    try:
        scenario = load_scenario(task.base, overrides=task.overrides)
        opts = task.options
        with RunDir(final) as run_dir:
            run = run_into(
                run_dir.stage,
                scenario,
                backend=opts.backend,
                platform=opts.platform,
                video=opts.video,
                figures=opts.figures,
            )
            row = result_row(task, run.summary(), time.perf_counter() - start)
            write_json(run_dir.path(ROW_FILE), row.to_json())
            run_dir.commit()
        return row
    except RunDirError:
        if (final / ROW_FILE).is_file():  # another process (a Dask retry) finished the same run
            return BatchRow.from_json(json.loads((final / ROW_FILE).read_text()))
        raise
    except Exception as exc:  # noqa: BLE001 -- any failure of one run is recorded, the batch goes on
        return failed_row(task, Outcome.ERROR, f"{type(exc).__name__}: {exc}", time.perf_counter() - start)


def result_row(task: Task, summary: Mapping[str, Any], wall_time_s: float) -> BatchRow:
    """A results row from a run's summary.json mapping."""
    return BatchRow(
        run_id=task.run_id,
        values=dict(task.values),
        outcome=summary["outcome"],
        t_final=summary["t_final"],
        final_distance=summary["final_distance"],
        minima=dict(summary.get("min_avoidance") or {}),
        wall_time_s=wall_time_s,
    )


def failed_row(task: Task, outcome: str, message: str, wall_time_s: float) -> BatchRow:
    """A results row for a run that recorded no simulation outcome (``error``, ``timeout_wall``)."""
    return BatchRow(
        run_id=task.run_id,
        values=dict(task.values),
        outcome=outcome,
        wall_time_s=wall_time_s,
        error=" ".join(message.split()),
    )


def _remove_tmp(runs_dir: str | Path, run_id: str | None = None) -> None:
    """What killed runs left in runs/ (staging folders, unheld locks): never counted as done."""
    remove_leftovers(Path(runs_dir), run_id or "*")
    pattern = f"{TMP_PREFIX}{run_id}-*" if run_id else f"{TMP_PREFIX}*"
    for path in Path(runs_dir).glob(pattern):  # the temporaries of earlier versions
        shutil.rmtree(path, ignore_errors=True)


def _timeout_row(task: Task, elapsed: float) -> BatchRow:
    _remove_tmp(task.runs_dir, task.run_id)
    limit = task.options.wall_limit_s
    message = f"wall-clock limit of {limit:g} s exceeded; run killed"
    return failed_row(task, Outcome.TIMEOUT_WALL, message, elapsed)


def _warm_up() -> None:
    """Import the backends' modules and load the compiled kernels once per worker."""
    from mm_mujoco.api import simulate

    tiny = {"obstacles": {"ellipses": [], "rods": []}, "sim": {"t_max": 0.05}}
    simulate(load_scenario(tiny), "ode")


# ---------------------------------------------------------------------------------------------
# the process pool: spawned workers, one task at a time each, killed when over their limit
# ---------------------------------------------------------------------------------------------


def _worker_main(conn: Any, runner: Runner, parent_pid: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the batch process's to handle
    threading.Thread(target=_exit_with_parent, args=(parent_pid,), daemon=True).start()
    _warm_up()
    conn.send(("ready", None))
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        conn.send(("row", runner(task)))


def _exit_with_parent(parent_pid: int) -> None:
    """A killed batch process must not leave workers running (they would race a resumed batch)."""
    while os.getppid() == parent_pid:
        time.sleep(_PARENT_POLL_S)
    os._exit(3)


class _Worker:
    """One spawned worker process and the task it is running."""

    def __init__(self, ctx: Any, runner: Runner) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(
            target=_worker_main, args=(child, runner, os.getpid()), daemon=True, name="mm-batch-worker"
        )
        self.born = time.perf_counter()
        self.proc.start()
        child.close()
        self.start_s: float | None = None  # spawn + import + warm-up [s], once ready
        self.task: Task | None = None
        self.since = 0.0

    def dispatch(self, task: Task) -> bool:
        """Send a task; False when the worker is already gone (its death is handled next)."""
        try:
            self.conn.send(task)
        except OSError:
            return False
        self.task, self.since = task, time.perf_counter()
        return True

    def overdue(self, now: float) -> bool:
        limit = self.task.options.wall_limit_s if self.task else None
        return limit is not None and now - self.since > limit

    def receive(self) -> tuple[str, Any] | None:
        """A message if one is waiting; ("dead", exitcode) once the process is gone."""
        try:
            if self.conn.poll():
                return self.conn.recv()
        except (EOFError, OSError):
            pass
        else:
            if self.proc.is_alive():
                return None
        self.proc.join()
        return ("dead", self.proc.exitcode)

    def kill(self) -> None:
        self.proc.kill()
        self.proc.join()
        self.conn.close()

    def stop(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.send(None)
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.kill()
        self.conn.close()


def _run_process_pool(
    tasks: Sequence[Task], workers: int, runner: Runner, record: Callable[[BatchRow], None]
) -> list[float]:
    """Run the tasks on ``workers`` spawned processes; returns each worker's start time [s]."""
    ctx = mp.get_context("spawn")
    queue = deque(tasks)
    pool = [_Worker(ctx, runner) for _ in range(min(workers, len(tasks)))]
    starts: list[float] = []
    try:
        while pool:
            for w in pool:
                if w.start_s is not None and w.task is None and queue and w.dispatch(queue[0]):
                    queue.popleft()
            wait_connections(
                [w.conn for w in pool] + [w.proc.sentinel for w in pool], timeout=_poll_timeout(pool)
            )
            served = [_serve(w, ctx, runner, queue, record, starts) for w in pool]
            pool = [w for w in served if w is not None]
    finally:
        for w in pool:
            if w is not None and w.task is not None:  # interrupted mid-run: drop its partial dir
                w.kill()
                _remove_tmp(w.task.runs_dir, w.task.run_id)
            elif w is not None:
                w.stop()
    return starts


def _poll_timeout(pool: Sequence[_Worker]) -> float:
    now = time.perf_counter()
    waits = [
        w.task.options.wall_limit_s - (now - w.since)
        for w in pool
        if w.task is not None and w.task.options.wall_limit_s is not None
    ]
    return max(0.01, min([1.0, *waits]))


def _serve(
    w: _Worker,
    ctx: Any,
    runner: Runner,
    queue: deque,
    record: Callable[[BatchRow], None],
    starts: list[float],
) -> _Worker | None:
    """Handle one worker's news; returns the worker to keep (maybe a fresh one) or None."""
    message = w.receive()
    if message is not None and message[0] == "ready":
        w.start_s = time.perf_counter() - w.born
        starts.append(w.start_s)
    elif message is not None and message[0] == "row":
        w.task = None
        record(message[1])
    elif message is not None:  # the process died
        if w.task is not None:
            _remove_tmp(w.task.runs_dir, w.task.run_id)
            elapsed = time.perf_counter() - w.since
            died = f"worker process died (exit code {message[1]})"
            record(failed_row(w.task, Outcome.ERROR, died, elapsed))
        elif w.start_s is None:
            raise RuntimeError(f"a batch worker failed to start (exit code {message[1]})")
        return _Worker(ctx, runner) if queue else None
    elif w.overdue(time.perf_counter()):
        task, elapsed = cast(Task, w.task), time.perf_counter() - w.since  # overdue: it has one
        w.kill()
        record(_timeout_row(task, elapsed))
        return _Worker(ctx, runner) if queue else None
    if w.task is None and not queue and w.start_s is not None:
        w.stop()
        return None
    return w


class KeptWorker:
    """Tasks one at a time in one spawned worker process kept between calls (its warm-up paid
    once); a run past its ``wall_limit_s`` is killed as ``timeout_wall`` and the next run gets a
    fresh process. What a caller that runs its own sequence of tasks (a tune trial's rungs) uses
    to honour the wall limit without a pool per call."""

    def __init__(self, runner: Runner = run_task) -> None:
        self._ctx = mp.get_context("spawn")
        self._runner = runner
        self._worker: _Worker | None = None

    def run(self, task: Task) -> BatchRow:
        w = self._ready()
        if w is None:
            return failed_row(task, Outcome.ERROR, "worker process failed to start", 0.0)
        if not w.dispatch(task):
            return self._dead(task, w.receive() or ("dead", None))
        while True:
            wait_connections([w.conn, w.proc.sentinel], timeout=_poll_timeout([w]))
            message = w.receive()
            if message is not None and message[0] == "row":
                w.task = None
                return cast(BatchRow, message[1])
            if message is not None:
                return self._dead(task, message)
            if w.overdue(time.perf_counter()):
                elapsed = time.perf_counter() - w.since
                w.kill()
                self._worker = None
                return _timeout_row(task, elapsed)

    def _ready(self) -> _Worker | None:
        """The kept worker, started (and warm) if there is none."""
        if self._worker is None:
            w = _Worker(self._ctx, self._runner)
            wait_connections([w.conn, w.proc.sentinel], timeout=_START_TIMEOUT_S)
            message = w.receive()
            if message is None or message[0] != "ready":
                if message is None:
                    w.kill()
                return None
            w.start_s, self._worker = time.perf_counter() - w.born, w
        return self._worker

    def _dead(self, task: Task, message: tuple[str, Any]) -> BatchRow:
        self._worker = None
        _remove_tmp(task.runs_dir, task.run_id)
        return failed_row(task, Outcome.ERROR, f"worker process died (exit code {message[1]})", 0.0)

    def close(self) -> None:
        if self._worker is not None:
            self._worker.stop()
            self._worker = None


# ---------------------------------------------------------------------------------------------
# Dask: the same tasks on a distributed cluster; a wall limit runs each in a killable child
# ---------------------------------------------------------------------------------------------


def _run_dask(
    tasks: Sequence[Task],
    workers: int,
    address: str | None,
    runner: Runner,
    record: Callable[[BatchRow], None],
) -> list[float]:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError(
            "executor: 'dask' needs dask[distributed] (pip install 'mm_mujoco[batch]')"
        ) from None
    with contextlib.ExitStack() as stack:
        if address:
            try:
                client = stack.enter_context(Client(address, timeout="20s"))
            except (OSError, TimeoutError) as exc:
                raise ConfigError(f"address: no Dask scheduler at {address} ({exc})") from None
        else:
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                )
            )
            client = stack.enter_context(Client(cluster))
        tag = uuid.uuid4().hex[:8]
        futures = {
            client.submit(dask_task, t, runner, key=f"mm-batch-{tag}-{t.run_id}", pure=False): t
            for t in tasks
        }
        for future in as_completed(list(futures)):
            task = futures.pop(future)
            try:
                row = future.result()
            except Exception as exc:  # noqa: BLE001 -- a lost worker loses one run, not the batch
                row = failed_row(task, Outcome.ERROR, f"dask: {type(exc).__name__}: {exc}", 0.0)
            record(row)
            future.release()
    return []


def dask_task(task: Task, runner: Runner = run_task) -> BatchRow:
    """A Dask task: the run itself, or, under a wall limit, the run in a child process."""
    if task.options.wall_limit_s is None:
        return runner(task)
    return _run_in_child(task, runner)


_CHILD_CODE = "from mm_mujoco.batch.workers import child_main; child_main()"


def child_main() -> None:
    """Entry of a child process: read (task, runner) pickled on stdin, warm up, say 'R', run it,
    write the pickled row on stdout."""
    task, runner = pickle.loads(sys.stdin.buffer.read())
    out = sys.stdout.buffer
    _warm_up()
    out.write(b"R")
    out.flush()
    out.write(pickle.dumps(runner(task)))
    out.flush()


def _run_in_child(task: Task, runner: Runner) -> BatchRow:
    """Run a task in a fresh interpreter; SIGKILL it when its wall limit passes (timer starts warm)."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    with tempfile.TemporaryFile() as errors:
        proc = subprocess.Popen(
            [sys.executable, "-c", _CHILD_CODE],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=errors,
            env=env,
        )
        assert proc.stdin is not None and proc.stdout is not None  # both PIPE
        try:
            proc.stdin.write(pickle.dumps((task, runner)))
            proc.stdin.close()
            proc.stdin = None  # communicate() would flush the closed pipe
            ready = select.select([proc.stdout], [], [], _START_TIMEOUT_S)[0]
            if not ready or os.read(proc.stdout.fileno(), 1) != b"R":
                proc.kill()
                proc.wait()
                errors.seek(0)
                tail = errors.read().decode(errors="replace").strip().splitlines()[-1:] or ["no output"]
                return failed_row(task, Outcome.ERROR, f"child process failed to start: {tail[0]}", 0.0)
            since = time.perf_counter()
            try:
                payload, _ = proc.communicate(timeout=task.options.wall_limit_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
                return _timeout_row(task, time.perf_counter() - since)
            if proc.returncode != 0:
                message = f"child process died (exit code {proc.returncode})"
                return failed_row(task, Outcome.ERROR, message, time.perf_counter() - since)
            return pickle.loads(payload)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
