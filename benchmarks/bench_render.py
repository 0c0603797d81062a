"""Parallel video rendering against the machine's own ceiling (issue 14), measured in one run.

On the first ``--frames`` frames of a short MuJoCo run of the bundled paper scenario (default
layout, 1280×720), alternating, ``--rounds`` times (other load on a shared machine comes and goes,
so the verdict uses medians of paired ratios):

1. ceiling  N identical CPU-bound processes (a fixed pure-Python loop) against one alone:
            C = N × t(one alone) / t(N together), the most any N-process speed-up can reach here;
2. 1 worker  :func:`mm_mujoco.render.video.render_run` with ``workers=1`` in a worker process
            (``LP_NUM_THREADS=1``, as each of N workers runs): frames per second while streaming
            (drawing, read-back, transfer, H.264 encoding until the mp4 is closed);
3. N workers the same with ``workers=N``, frames bit-identical (checked here on the decoded video).

R = fps(N workers) / fps(1 worker); X = R / C; target X ≥ 0.9. Also printed: the in-process
renderer (this process, llvmpipe with its default thread count), i.e. what ``--render-workers 1``
does, and worker start-up (spawn, import, GL context: once per render, apart from the rate).

Usage: ``python benchmarks/bench_render.py [--workers N] [--frames 90] [--rounds 3] [--size 1280x720]``
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

import mm_mujoco as mm  # sets MUJOCO_GL=egl before mujoco is imported
from mm_mujoco.render import video as render
from mm_mujoco.render.frames import available_cores

TARGET = 0.9
_LOOP = 6_000_000  # iterations of the ceiling's CPU-bound job (~0.5–1 s on one core)


def cpu_job(_: int = 0) -> float:
    """A fixed single-threaded CPU-bound job; its own wall time [s]."""
    start = time.perf_counter()
    x = 0
    for i in range(_LOOP):
        x = (x * 31 + i) % 1_000_003
    return time.perf_counter() - start


def ceiling(n: int, pool: multiprocessing.pool.Pool) -> float:
    """N × t(one job alone) / t(N jobs at once, one per process)."""
    alone = min(pool.map(cpu_job, [0]) for _ in range(2))[0]
    start = time.perf_counter()
    pool.map(cpu_job, range(n), chunksize=1)
    together = time.perf_counter() - start
    return n * alone / together


def short_run(t_max: float):
    """(Run, model) of the paper scenario in MuJoCo, cut at ``t_max`` [s]."""
    from mm_mujoco.sim.backend import simulate
    from mm_mujoco.sim.mjcf import compile_model

    scenario = mm.load_scenario(overrides=[("sim.t_max", t_max)])
    return simulate(scenario), compile_model(scenario)


def render_rate(run, model, out: Path, size, workers: int) -> tuple[float, float, int]:
    """(frames per second while streaming, start-up [s], frames) of one render."""
    options = render.video_options(size=size, speed=render.DEFAULT_SPEED, workers=workers)
    result = render.render_run(run, model, out, options)
    return result.frames / result.timings["frames_s"], result.timings["setup_s"], result.frames


def _render_in_worker(args) -> tuple[float, float, int]:
    """:func:`render_rate` with one worker, run in a fresh process limited to one llvmpipe thread
    (what each of N workers gets), so that '1 worker' and 'N workers' differ only in N."""
    os.environ["LP_NUM_THREADS"] = "1"
    t_max, out, size = args
    run, model = short_run(t_max)
    return render_rate(run, model, Path(out), size, 1)


def same_frames(a: Path, b: Path) -> bool:
    """Whether two videos decode to the same frames, bit for bit (read side by side)."""
    import imageio

    with imageio.get_reader(a, format="FFMPEG") as ra, imageio.get_reader(b, format="FFMPEG") as rb:
        if ra.count_frames() != rb.count_frames():
            return False
        return all(np.array_equal(x, y) for x, y in zip(ra, rb, strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=available_cores())
    parser.add_argument("--frames", type=int, default=90, help="frames per measurement")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--size", default="1280x720")
    args = parser.parse_args()
    n, size = args.workers, render.parse_size(args.size)
    t_max = args.frames * render.DEFAULT_SPEED / render.DEFAULT_FPS - 1e-6  # → exactly --frames frames
    work = Path(tempfile.mkdtemp(prefix="bench_render_"))
    run, model = short_run(t_max)
    print(
        f"{args.frames} frames of the paper run (t <= {t_max:.1f} s), {size[0]}x{size[1]} "
        f"{render.DEFAULT_LAYOUT} layout; {n} workers on {available_cores()} available cores, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    ceilings, ones, many, local, starts = [], [], [], [], []
    context = multiprocessing.get_context("spawn")
    with context.Pool(n) as pool, context.Pool(1) as solo:
        pool.map(cpu_job, range(n))  # warm the processes
        for k in range(args.rounds):
            ceilings.append(ceiling(n, pool))
            ones.append(solo.apply(_render_in_worker, ((t_max, str(work / f"one{k}"), size),))[0])
            rate, start, _ = render_rate(run, model, work / f"many{k}", size, n)
            many.append(rate)
            starts.append(start)
            local.append(render_rate(run, model, work / f"local{k}", size, 1)[0])
            print(
                f"  round {k + 1}: ceiling {ceilings[-1]:.2f}, frames/s: 1 worker {ones[-1]:.2f}, "
                f"{n} workers {many[-1]:.2f}, in-process {local[-1]:.2f}"
            )
    same = same_frames(work / "one0" / "video.mp4", work / "many0" / "video.mp4")
    r = statistics.median(m / o for m, o in zip(many, ones, strict=True))
    c = statistics.median(ceilings)
    x = statistics.median(m / o / cc for m, o, cc in zip(many, ones, ceilings, strict=True))
    vs_local = statistics.median(m / lo for m, lo in zip(many, local, strict=True))
    print(
        f"  {n}-worker start-up (spawn, import, GL), once per render: {statistics.median(starts):.2f} s; "
        f"{n} workers / in-process: {vs_local:.2f}; videos bit-identical: {same}"
    )
    verdict = "OK" if x >= TARGET else "BELOW TARGET"
    print(
        f"parallel render: {n} workers / 1 worker = {r:.2f}, machine ceiling {c:.2f}, "
        f"ratio to ceiling {x:.2f} (target >= {TARGET}: {verdict})"
    )
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
