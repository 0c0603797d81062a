"""Video pipeline speed against bare ``mujoco.Renderer.render()`` (issue 4), in one run.

1. The bundled paper scenario (MuJoCo, wheeled) simulated with video: wall time of the whole
   thing, of the simulation alone, and the in-run render rate.
2. On the first ``--frames`` frames of that run, at the same size and camera and on the same poses,
   alternating bare and pipeline five times (other load on a shared machine comes and goes, so
   the verdict uses the median of the five paired ratios):
   bare      ``mujoco.Renderer``: set qpos + kinematics, ``update_scene``, ``render()``
   pipeline  :func:`mm_mujoco.render.render_run` (the work of ``render RUN_DIR``): kinematics
             for every sample, trail, text, read-back, H.264 encoding in ffmpeg beside rendering,
             until the mp4 is closed ("streaming"); the whole call adds GL/ffmpeg start-up and
             the poster and keyframes stills (a fixed ~1–2 s, reported apart).
   Target: streaming pipeline ≥ 0.8 × bare frame rate.

Usage: ``python benchmarks/bench_render.py [--size 1280x720] [--camera overview] [--frames 150]``
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import mm_mujoco as mm  # sets MUJOCO_GL=egl before mujoco is imported
from mm_mujoco import render
from mm_mujoco.results import Run, load_run, prepare_run_dir, write_run

TARGET_RATIO = 0.8
ROUNDS = 5  # alternating bare / pipeline measurements; the median paired ratio is reported


def frame_samples(times, frame_dt: float) -> list[int]:
    """The sample index each frame shows (the schedule of render.frames_due, plus the last)."""
    shown, frames = [], 0
    for i, t in enumerate(times):
        due = render.frames_due(t, frames, frame_dt)
        shown += [i] * due
        frames += due
    if shown and shown[-1] != len(times) - 1:
        shown.append(len(times) - 1)
    return shown


def truncated_run_dir(run_dir: Path, samples: int, out: Path) -> Path:
    """A copy of a run directory cut to its first ``samples`` samples."""
    run = load_run(run_dir)
    cut = {name: getattr(run, name)[:samples] for name in ("t", "state", "u", "L", "Ldot", "minima")}
    extra = {k: v[:samples] for k, v in run.extra_arrays.items()}
    short = Run(**{**run.__dict__, **cut, "extra_arrays": extra})
    out = prepare_run_dir(out, run.scenario)
    write_run(short, out, figures=False)
    shutil.copy(run_dir / "model.xml", out / "model.xml")
    return out


def cpu_seconds() -> float:
    """User + system CPU time of this process (llvmpipe's threads included) and its reaped
    children (ffmpeg) [s]: a cost that other load on the machine hardly changes."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def bare_rate(run_dir: Path, frames: list[int], size: tuple[int, int], camera: str) -> tuple[float, float]:
    """(frames per second, CPU seconds per frame) of mujoco.Renderer on the poses of ``frames``."""
    import mujoco

    run = load_run(run_dir)
    model = mujoco.MjModel.from_xml_path(str(run_dir / "model.xml"))
    data = mujoco.MjData(model)
    qpos = run.extra_arrays["qpos"]
    with mujoco.Renderer(model, size[1], size[0]) as renderer:
        start, cpu = time.perf_counter(), cpu_seconds()
        for i in frames:
            data.qpos[:] = qpos[i]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            mujoco.mj_camlight(model, data)
            renderer.update_scene(data, camera)
            renderer.render()
        wall = time.perf_counter() - start
        return len(frames) / wall, (cpu_seconds() - cpu) / len(frames)


def pipeline_rates(run_dir: Path, size, camera: str, out: Path) -> tuple[float, float, float]:
    """(streaming, whole-call) frames per second of the video pipeline on a run directory, and
    its CPU seconds per frame (whole call, ffmpeg included).

    Streaming: per-sample rendering, text, trail, read-back and encoding until the mp4 is closed.
    Whole call: plus GL/ffmpeg start-up, poster.png and keyframes.png.
    """
    import mujoco

    run = load_run(run_dir)
    model = mujoco.MjModel.from_xml_path(str(run_dir / "model.xml"))
    options = render.video_options(camera=camera, size=size)
    start, cpu = time.perf_counter(), cpu_seconds()
    recorder = render.render_run(run, model, out, options)
    whole = time.perf_counter() - start
    cpu = (cpu_seconds() - cpu) / recorder.frames
    streaming = recorder.timings["frames_s"] + recorder.timings["flush_s"]
    return recorder.frames / streaming, recorder.frames / whole, cpu


def paper_video(run_dir: Path, size: tuple[int, int], camera: str) -> Run:
    """Simulate the bundled paper scenario with video into ``run_dir``; print the wall times."""
    from mm_mujoco.mujoco_backend import write_model_xml

    scenario = mm.load_scenario()
    prepare_run_dir(run_dir, scenario)
    start = time.perf_counter()
    run = render.simulate_with_video(scenario, run_dir, size=size, camera=(camera,))
    wall = time.perf_counter() - start
    write_model_xml(scenario, run_dir / "model.xml")
    write_run(run, run_dir, figures=False)
    video = run.extra_summary["video"]
    print(f"paper video: {run.outcome} at t = {run.t_final:.1f} s, {video['frames']} frames "
          f"({video['frames'] / video['fps']:.1f} s at {video['fps']} fps, speed {video['speed']:g}), "
          f"{size[0]}x{size[1]} {camera}, GL {video['gl']}")  # fmt: skip
    phases = ", ".join(f"{k[:-2]} {video[k]:.1f}" for k in ("setup_s", "frames_s", "flush_s", "stills_s"))
    print(f"  wall time {wall:.1f} s: video {video['render_wall_s']:.1f} s ({phases}), "
          f"simulation and the rest {wall - video['render_wall_s']:.1f} s")  # fmt: skip
    return run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="1280x720")
    parser.add_argument("--camera", default="overview", choices=render.CAMERAS)
    parser.add_argument("--frames", type=int, default=60, help="frames per comparison round")
    parser.add_argument("--out", type=Path, default=None, help="keep the paper run here")
    parser.add_argument("--reuse", type=Path, default=None,
                        help="skip the paper video: compare rates on this earlier --out")  # fmt: skip
    args = parser.parse_args()
    size = render.parse_size(args.size)
    work = Path(tempfile.mkdtemp(prefix="bench_render_"))
    run_dir = args.out or work / "paper"

    if args.reuse is None:
        run = paper_video(run_dir, size, args.camera)
    else:
        run_dir, run = args.reuse, load_run(args.reuse)
        print(f"paper run reused from {run_dir} (no paper video timing)")

    frame_dt = render.DEFAULT_SPEED / render.DEFAULT_FPS
    shown = frame_samples(run.t, frame_dt)[: args.frames]
    short_dir = truncated_run_dir(run_dir, shown[-1] + 1, work / "short")
    shown = frame_samples(load_run(short_dir).t, frame_dt)
    bare, stream, whole, bare_cpu, pipe_cpu = [], [], [], [], []
    for round_ in range(ROUNDS):
        rate, cpu = bare_rate(short_dir, shown, size, args.camera)
        bare.append(rate)
        bare_cpu.append(cpu)
        rates = pipeline_rates(short_dir, size, args.camera, work / f"out{round_}")
        stream.append(rates[0])
        whole.append(rates[1])
        pipe_cpu.append(rates[2])
    b, p, w = (sum(x) / len(x) for x in (bare, stream, whole))
    print(f"{len(shown)} frames, {size[0]}x{size[1]} {args.camera}, load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs, frames/s (rounds):")  # fmt: skip
    for label, mean, rounds in (("bare Renderer.render()", b, bare),
                                ("video pipeline, streaming", p, stream),
                                ("  whole call (+ setup, poster, keyframes)", w, whole)):  # fmt: skip
        print(f"  {label:42s} {mean:6.2f}  ({', '.join(f'{x:.2f}' for x in rounds)})")
    ratio = statistics.median(x / y for x, y in zip(stream, bare, strict=True))
    verdict = "OK" if ratio >= TARGET_RATIO else "BELOW TARGET"
    print(f"  streaming pipeline / bare: median paired ratio {ratio:.2f} (target >= {TARGET_RATIO}): "
          f"{verdict}; ratio of means {p / b:.2f}; whole call / bare {w / b:.2f}")  # fmt: skip
    cb, cp = statistics.median(bare_cpu), statistics.median(pipe_cpu)
    print(f"  CPU per frame (median): bare {1e3 * cb:.0f} ms, whole pipeline with ffmpeg "
          f"{1e3 * cp:.0f} ms: bare / pipeline = {cb / cp:.2f}")  # fmt: skip
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
