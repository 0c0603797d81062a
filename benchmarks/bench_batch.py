"""Batch speed, in one run: 2 workers vs 1 on 16 ODE runs, per-run overhead, parent memory.

    .venv/bin/python benchmarks/bench_batch.py [--runs 16] [--tiny 1000]

Targets (issue 6): with 2 workers the 16-run batch finishes ≥ 1.7× faster than with 1; per-run
overhead (start, import, model build) < 1 s; over a 1000-run batch of tiny scenarios the parent's
memory stays flat. Needs 2 free cores for a fair speed-up (other load on the machine lowers it).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import threading
import time
from pathlib import Path

from mm_mujoco.batch.runner import read_rows, run_batch
from mm_mujoco.config.load import bundled_config_path

TINY = {
    "workspace": {"width": 20.0, "height": 20.0},
    "target": {"center": [15.0, 14.0], "radius": 0.5},
    "obstacles": {"ellipses": [], "rods": []},
    "sim": {"t_max": 0.2, "output_dt": 0.05},
}


def paper_batch(runs: int) -> dict:
    return {
        "base": str(bundled_config_path("paper_3mm.yaml")),
        "sweep": {"obstacles.random.seed": {"range": [0, runs]}},
        "run": {"backend": "ode"},
    }


def rss_mib() -> float:
    """The resident memory of this (the batch's parent) process [MiB]."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def simulated_wall(out: Path) -> float:
    """Σ of each run's own simulation wall time (summary.json wall_time_s) [s]."""
    return sum(
        json.loads((out / "runs" / r["run_id"] / "summary.json").read_text())["wall_time_s"]
        for r in read_rows(out)
    )


def _cpu_work(_: int) -> float:
    """A fixed CPU-bound job (one ODE paper run) and its own duration [s]."""
    from mm_mujoco import load_scenario
    from mm_mujoco.ode import backend as ode

    scenario = load_scenario(bundled_config_path("paper_3mm.yaml"))
    start = time.perf_counter()
    for _ in range(3):
        ode.simulate(scenario)
    return time.perf_counter() - start


def machine_ceiling() -> float:
    """How much faster 2 processes do 2 identical jobs than 1 process does one after the other:
    the ceiling this machine puts on any 2-worker speed-up (2.0 on two independent cores)."""
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_cpu_work, [0, 1])  # warm: imports and compiled kernels
        alone = min(pool.map(_cpu_work, [0]))
        together = max(pool.map(_cpu_work, [0, 1]))
    ceiling = 2 * alone / together
    print(
        f"machine ceiling: one job {alone:.2f} s alone, {together:.2f} s with a second beside it -> "
        f"2-process speed-up at most {ceiling:.2f}x"
    )
    return ceiling


def speedup(root: Path, runs: int) -> None:
    times, results = {}, {}
    for workers in (1, 2):
        out = root / f"paper-{workers}"
        start = time.perf_counter()
        results[workers] = run_batch(paper_batch(runs), out, workers=workers, progress=False)
        times[workers] = time.perf_counter() - start
        starts = ", ".join(f"{s:.2f}" for s in results[workers].worker_start_s)
        print(f"{runs} ODE paper runs, {workers} worker(s): {times[workers]:.2f} s (worker start {starts} s)")
    print(f"speed-up 2 vs 1 workers: {times[1] / times[2]:.2f}x (target >= 1.7x)")
    ceiling = machine_ceiling()
    print(f"batch speed-up / machine ceiling: {times[1] / times[2] / ceiling:.2f}")
    one = results[1]
    out = root / "paper-1"
    task_wall = sum(r["wall_time_s"] for r in read_rows(out))
    sim_wall = simulated_wall(out)
    start_s = one.worker_start_s[0]
    print(f"worker start (spawn + import + kernel load), once per worker: {start_s:.2f} s")
    print(
        f"per-run overhead inside the worker (scenario build + writing the run dir): "
        f"{(task_wall - sim_wall) / runs:.3f} s"
    )
    print(
        f"per-run overhead of the whole batch (1 worker: (wall - Σ simulation) / runs, incl. "
        f"start, validation, report): {(times[1] - sim_wall) / runs:.3f} s (target < 1 s)"
    )


def memory(root: Path, count: int) -> None:
    batch = {"base": TINY, "sweep": {"initial.v0": [round(0.5 + i / count, 6) for i in range(count)]}}
    out = root / "tiny"
    samples: list[tuple[int, float]] = []
    stop = threading.Event()

    def sample() -> None:
        log = out / "results.jsonl"
        while not stop.is_set():
            done = sum(1 for _ in log.open()) if log.is_file() else 0
            samples.append((done, rss_mib()))
            stop.wait(0.25)

    thread = threading.Thread(target=sample, daemon=True)
    before = rss_mib()
    start = time.perf_counter()
    thread.start()
    result = run_batch(batch, out, workers=2, progress=False)
    stop.set()
    thread.join()
    wall = time.perf_counter() - start
    print(
        f"{count} tiny runs, 2 workers: {wall:.1f} s ({1000 * wall / count:.0f} ms per run), "
        f"outcomes {result.outcomes}"
    )

    def at(fraction: float) -> float:
        return next(rss for done, rss in samples if done >= fraction * count)

    marks = {f: at(f) for f in (0.1, 0.5, 1.0)}
    print(
        f"parent RSS [MiB]: before {before:.1f}, at 10 % {marks[0.1]:.1f}, 50 % {marks[0.5]:.1f}, "
        f"100 % {marks[1.0]:.1f}, peak incl. report {max(r for _, r in samples):.1f}"
    )
    print(f"parent RSS growth from 10 % to 100 % of the runs: {marks[1.0] - marks[0.1]:+.1f} MiB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--tiny", type=int, default=1000)
    args = parser.parse_args()
    print(
        "load average (1, 5, 15 min) at the start: "
        + ", ".join(f"{v:.2f}" for v in os.getloadavg())
        + f" on {os.cpu_count()} CPUs"
    )
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        root = Path(tmp)
        if args.runs:
            speedup(root, args.runs)
        if args.tiny:
            memory(root, args.tiny)


if __name__ == "__main__":
    main()
