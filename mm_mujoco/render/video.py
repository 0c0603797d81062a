"""Offscreen rendering of MuJoCo runs to H.264 mp4, headless (EGL or OSMesa).

Two entry points give the same frames: :func:`simulate_with_video` simulates and then renders the
recorded run, :func:`render_run_dir` renders a finished run directory from its recorded ``qpos``.
Each frame is drawn from a private ``MjData`` posed from the sample (kinematics recomputed), so
rendering never touches the simulation; with ``workers`` > 1 the frames are split over worker
processes (:mod:`mm_mujoco.render.frames`) and reassembled in order into one H.264 stream.

Frame k shows the first sample at or after simulated time k·speed/fps (duplicated when samples are
sparser than frames), plus one last frame at the final sample. What a frame shows
(:mod:`mm_mujoco.render.scene`): the layout's panels (default ``split``: the whole workspace and
the robot close up side by side), a legend, the target under a translucent beacon, the
end-effector path, rods drawn dark, and the text rows (t, distance to the target, v0).
Overlays are objects (:class:`Overlay`): :func:`default_overlays` lists the built-in ones, and
callers add their own (route waypoints, steering) with ``overlays=``.

Outputs in the run directory: ``video.mp4`` (the layout video), ``poster.png`` (its last frame) and
``keyframes.png`` (the whole path with robot snapshots from the ``overview`` camera, like the
paper's Fig. 2); a single-camera video is ``video-<camera>.mp4`` with ``poster-<camera>.png``.
Every file is written under a temporary name and moved into place when complete; ``render``
refuses to replace an existing video unless ``force``; ``summary.json`` lists the videos present
(``videos``: file name → what it shows).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from mm_mujoco.errors import RenderError
from mm_mujoco.render.encode import Mp4Writer, write_png
from mm_mujoco.render.frames import Drawing, FrameSource
from mm_mujoco.render.moving import obstacle_placer
from mm_mujoco.render.options import (
    CAMERAS,
    DEFAULT_FPS,
    DEFAULT_LAYOUT,
    DEFAULT_SPEED,
    VideoOptions,
    check_cameras,
    check_frame_count,
    parse_size,
    resolve_options,
    video_options,
)
from mm_mujoco.render.overlays import (
    Overlay,
    OverlayItems,
    Samples,
    default_overlays,
    disc_legend,
    end_effector_path,
    frame_spec,
    frame_specs,
    model_legend,
)
from mm_mujoco.render.scene import (
    GL_BACKENDS,
    LAYOUTS,
    FrameRenderer,
    FrameSpec,
    Geom,
    LegendEntry,
    Mocap,
    Polyline,
    gl_order,
    make_gl_context,
    make_layout,
)
from mm_mujoco.runs.progress import Progress, run_outcome
from mm_mujoco.runs.results import Run, load_run, write_json
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim import names
from mm_mujoco.sim.recording import MujocoRecording

if TYPE_CHECKING:
    from mm_mujoco.sim.platforms import Platform

__all__ = [
    "CAMERAS",
    "GL_BACKENDS",
    "LAYOUTS",
    "FrameRenderer",
    "Geom",
    "LegendEntry",
    "Overlay",
    "OverlayItems",
    "Polyline",
    "Samples",
    "VideoOptions",
    "default_overlays",
    "make_gl_context",
    "render_run",
    "render_run_dir",
    "simulate_with_video",
    "video_options",
    "DEFAULT_FPS",
    "DEFAULT_LAYOUT",
    "DEFAULT_SPEED",
    "check_cameras",
    "parse_size",  # video_options
]

# the render time is estimated from the time per frame after the first ESTIMATE_FRAMES (which
# include the workers' first scenes and fonts, twice as slow on the car run), over as many more
ESTIMATE_FRAMES = 10
KEYFRAME_CAMERA = names.OVERVIEW
V0_COLUMN = 3  # v0 is state column n + 3 (the paper's order)
GHOST_ALPHA = 0.35  # opacity of the earlier robot snapshots in keyframes.png


# ---------------------------------------------------------------------------------------------
# options
# ---------------------------------------------------------------------------------------------


def frames_due(t: float, frames_done: int, frame_dt: float) -> int:
    """How many frames are due at a sample at time ``t`` [s] (frame k at k·frame_dt), given
    ``frames_done`` already written. A relative tolerance absorbs the float error of sample times.
    """
    due = math.floor(t / frame_dt * (1.0 + 1e-12) + 1e-9) + 1
    return max(due - frames_done, 0)


def frame_schedule(times: Sequence[float] | np.ndarray, frame_dt: float) -> list[tuple[int, int]]:
    """(sample index, how many frames show it) in order: the schedule of :func:`frames_due`, plus
    the final sample when it fell between frames."""
    schedule: list[tuple[int, int]] = []
    frames = 0
    for i, t in enumerate(times):
        due = frames_due(t, frames, frame_dt)
        if due:
            schedule.append((i, due))
            frames += due
    if len(times) and (not schedule or schedule[-1][0] != len(times) - 1):
        schedule.append((len(times) - 1, 1))
    return schedule


def count_frames(times: Sequence[float] | np.ndarray, frame_dt: float) -> int:
    """Frames a video of samples at ``times`` [s] gets (see :func:`frame_schedule`)."""
    return sum(repeat for _, repeat in frame_schedule(times, frame_dt))


# ---------------------------------------------------------------------------------------------
# one video job
# ---------------------------------------------------------------------------------------------


def make_drawing(
    model: Any, scenario: Scenario, options: VideoOptions, overlays: Sequence[Overlay]
) -> Drawing:
    """The layouts (one per video file), legend and scene capacity of a video job."""
    fovy = float(model.vis.global_.fovy)
    cameras = options.cameras if options.layout == "single" else (names.OVERVIEW,)
    layouts = [
        make_layout(options.layout, options.size, scenario.workspace, fovy, camera) for camera in cameras
    ]
    legend = model_legend(model)
    for overlay in overlays:
        legend += overlay.legend()
    if options.discs:
        legend.append(disc_legend(model))
    extra = sum(overlay.max_geoms for overlay in overlays)
    groups = (_disc_group(),) if options.discs else ()
    return Drawing(model, options.size, layouts, legend, options.gl, extra, groups)


def _disc_group() -> int:
    from mm_mujoco.sim.mjcf import DISC_GROUP

    return DISC_GROUP


@dataclass
class VideoResult:
    """What one render wrote: files, frame count, wall time per phase [s], GL backend, the
    speed it drew at [sim s per video s]."""

    written: list[Path]
    frames: int
    timings: dict[str, float]
    gl: str | None
    workers: int
    speed: float = DEFAULT_SPEED

    @property
    def wall_s(self) -> float:
        return sum(self.timings.values())


def _render_videos(
    samples: Samples,
    source: FrameSource,
    out_dir: Path,
    options: VideoOptions,
    overlays: Sequence[Overlay],
    progress: Progress | None,
) -> VideoResult:
    """Draw the frames of ``samples`` through ``source`` into the videos, posters and keyframes;
    ``progress`` is told the frame count first, then the render time expected from the time per
    frame measured early on (:data:`ESTIMATE_FRAMES`)."""
    timings = {"setup_s": 0.0, "frames_s": 0.0, "stills_s": 0.0}
    duration = float(samples.t[-1]) if len(samples.t) else 0.0
    check_frame_count(options, duration)
    options = options.for_duration(duration)
    assert options.speed is not None
    total = count_frames(samples.t, options.frame_dt)
    schedule = frame_schedule(samples.t, options.frame_dt)
    if progress is not None:
        progress.note(
            f"{total} frames, a {total / options.fps:.1f} s video of {duration:.1f} s simulated "
            f"({options.speed:g}x, {options.fps} fps)"
        )
    start = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    writers = [Mp4Writer(out_dir / name, options.size, options.fps) for name in options.videos()]
    bar = progress
    last: tuple[np.ndarray, ...] = ()
    try:
        gl = source.gl_backend
        timings["setup_s"] = time.perf_counter() - start
        done, early, estimated = 0, (0, 0.0), bar is None  # early: (frames, time) at ESTIMATE_FRAMES
        for (_, repeat), frames in zip(
            schedule, source.frames(frame_specs(samples, schedule, overlays)), strict=True
        ):
            for writer, frame in zip(writers, frames, strict=True):
                writer.write(frame, repeat)
            done += repeat
            last = frames
            if bar is not None:
                bar.update(done, total)
                now = time.perf_counter()
                if not early[0] and done >= ESTIMATE_FRAMES:
                    early = (done, now)
                elif not estimated and early[0] and done - early[0] >= ESTIMATE_FRAMES and done < total:
                    bar.note(render_estimate(now - early[1], early[0], done, total))
                    estimated = True
        videos = [writer.close() for writer in writers]
        mark = time.perf_counter()
        timings["frames_s"] = mark - start - timings["setup_s"]
        stills = [
            write_png(out_dir / name, np.flipud(frame))
            for name, frame in zip(options.posters(), last, strict=True)
        ]
        if options.layout != "single":
            stills.append(write_png(out_dir / "keyframes.png", _keyframes(samples, source, overlays)))
        timings["stills_s"] = time.perf_counter() - mark
    except BaseException:
        for writer in writers:
            writer.abort()
        raise
    finally:
        if bar is not None:
            bar.close(f"{total} frames")
    return VideoResult([*videos, *stills], total, timings, gl, options.workers, options.speed)


def render_estimate(elapsed: float, first: int, done: int, total: int) -> str:
    """The render time still expected, from ``elapsed`` [s] for frames ``first`` to ``done``."""
    per = elapsed / max(done - first, 1)
    left = per * (total - done)
    when = f"{left:.0f} s" if left < 120 else f"{left / 60:.1f} min"
    return f"{per:.2f} s per frame (frames {first}-{done}): about {when} for the other {total - done}"


def _keyframes(samples: Samples, source: FrameSource, overlays: Sequence[Overlay]) -> np.ndarray:
    """The overview camera: the final pose, translucent earlier snapshots, the whole trail."""
    from mm_mujoco.report.plots import SNAPSHOTS, snapshot_indices

    picks = snapshot_indices(samples.ee[:, :2], SNAPSHOTS)
    last = len(samples.t) - 1
    final = frame_spec(samples, last, overlays)
    digits = 0 if samples.t[last] >= 20 else 1
    times = ", ".join(f"{samples.t[i]:.{digits}f}" for i in picks)
    ghosts = [(samples.qpos[i], samples.mocap_at(i)) for i in picks if i != last]
    return np.flipud(source.call(draw_keyframes, final, ghosts, ("snapshots at t [s]", times)))


def draw_keyframes(
    renderer: FrameRenderer,
    final: FrameSpec,
    ghosts: Sequence[tuple[np.ndarray, Mocap | None]],
    text: tuple[str, str],
) -> np.ndarray:
    """The keyframes still on ``renderer`` (module level: runs in a render worker too); a ghost
    is a snapshot (qpos, and the moving obstacles' mocap poses then, drawn translucent with it)."""
    renderer.set_qpos(final.qpos, final.mocap)
    renderer.update_scene(renderer.camera_id(KEYFRAME_CAMERA))
    for qpos, mocap in ghosts:
        renderer.set_qpos(qpos, mocap)
        renderer.add_ghost(GHOST_ALPHA)
    renderer.set_qpos(final.qpos, final.mocap)
    for item in final.geoms:
        renderer.add(item)
    return renderer.draw(text)


def describe(options: VideoOptions, result: VideoResult) -> dict[str, dict[str, Any]]:
    """``summary.json`` entries (``videos``): video file name → what it shows and how it was made."""
    shared = {
        "layout": options.layout,
        "size": list(options.size),
        "fps": options.fps,
        "speed": result.speed,
        "frames": result.frames,
        "trail": options.trail,
        "discs": options.discs,
        "gl": result.gl,
        "workers": result.workers,
        "render_wall_s": round(result.wall_s, 3),
        **{key: round(value, 3) for key, value in result.timings.items()},
    }
    cameras = (
        [[c] for c in options.cameras] if options.layout == "single" else [[names.OVERVIEW, names.CHASE]]
    )
    return {
        name: {**shared, "cameras": cams, "poster": poster}
        for name, cams, poster in zip(options.videos(), cameras, options.posters(), strict=True)
    }


# ---------------------------------------------------------------------------------------------
# entry points
# ---------------------------------------------------------------------------------------------


def run_samples(run: Run, model: Any) -> Samples:
    """The samples of a MuJoCo Run (``run.recording.qpos``) of ``model``."""
    qpos = None if run.recording is None else cast(MujocoRecording, run.recording).qpos
    if qpos is None:
        raise RenderError(f"run: no recorded qpos ({run.backend} run); render needs a MuJoCo run")
    if qpos.shape[1:] != (model.nq,):
        raise RenderError(f"run_dir: qpos has {qpos.shape[1]} columns, the model nq = {model.nq}")
    v0 = run.state[:, run.scenario.n + V0_COLUMN]
    ee = end_effector_path(model, qpos)
    return Samples(run.scenario, run.t, qpos, ee, v0, run.arrays(), obstacle_placer(model, run.scenario))


def simulate_with_video(
    scenario: Scenario,
    out_dir: str | Path,
    *,
    platform: Platform | str | None = None,
    progress: Callable[[float], None] | None = None,
    render_progress: Progress | None = None,
    overlays: Sequence[Overlay] | None = None,
    options: VideoOptions | None = None,
    **keywords: Any,
) -> Run:
    """Run the MuJoCo backend, then render its video into ``out_dir`` (``video.mp4``,
    ``poster.png``, ``keyframes.png`` by default). The trajectory is the one
    :func:`mujoco_backend.simulate` gives without video, bit for bit: nothing is drawn from the
    simulation's data. With ``workers`` > 1 the render workers start (and make their GL contexts)
    while the simulation runs.

    Args:
        options: the checked :class:`VideoOptions` (the command line's), or else ``keywords``,
            those of :func:`video_options` (layout, camera, size, fps, speed, trail, discs, gl,
            workers); an existing video is replaced (a run owns its folder).
        overlays: drawn over the model (None: :func:`default_overlays`).
        render_progress: told the frames done (a bar on a terminal, lines elsewhere).

    Returns:
        The Run, with ``extra_summary["videos"]`` describing what was rendered.

    Raises:
        RenderError: a bad option (named), no GL context, or ffmpeg failing.
    """
    from mm_mujoco.sim.backend import simulate
    from mm_mujoco.sim.mjcf import compile_model

    opts = replace(resolve_options(options, **keywords), force=True)
    check_frame_count(opts, scenario.sim.t_max)
    gl_order(opts.gl)  # a bad MUJOCO_GL fails now, before the simulation
    model = compile_model(scenario, platform or scenario.mujoco.platform)
    overlays = default_overlays(scenario, model, opts.trail) if overlays is None else list(overlays)
    with FrameSource(make_drawing(model, scenario, opts, overlays), opts.workers) as source:
        run = simulate(scenario, platform, progress=progress)
        if isinstance(progress, Progress):
            progress.close(run_outcome(run))  # the simulation's bar ends before the frames' starts
        result = _render_videos(
            run_samples(run, model), source, Path(out_dir), opts, overlays, render_progress
        )
    run.extra_summary["videos"] = describe(opts, result)
    return run


def _run_model(run_dir: Path, run: Run) -> Any:
    """The model that ran: the run directory's ``model.xml``, else rebuilt from its scenario."""
    import mujoco

    xml = run_dir / "model.xml"
    if xml.is_file():
        return mujoco.MjModel.from_xml_path(str(xml))
    from mm_mujoco.sim.mjcf import compile_model

    platform = run.platform or run.scenario.mujoco.platform
    return compile_model(run.scenario, platform)


def _refuse_existing(out: Path, options: VideoOptions, shown: Path | None = None) -> None:
    """RenderError when a video ``options`` would write exists in ``out`` (named as in ``shown``)."""
    if options.force:
        return
    present = [name for name in options.videos() if (out / name).exists()]
    if present:
        raise RenderError(
            f"{(shown or out) / present[0]}: exists; force=True replaces it "
            "(or camera=NAME writes video-NAME.mp4 beside it)"
        )


def render_run_dir(
    run_dir: str | Path,
    *,
    progress: Progress | None = None,
    out_dir: str | Path | None = None,
    overlays: Sequence[Overlay] | None = None,
    options: VideoOptions | None = None,
    **keywords: Any,
) -> list[Path]:
    """Render a finished MuJoCo run directory from its recorded ``qpos`` (no simulation).

    ``options`` a :class:`VideoOptions`, or else ``keywords`` as :func:`video_options`; the same
    frames as :func:`simulate_with_video` for the same options. An existing video of the same name
    is refused unless ``force=True``. Afterwards ``summary.json`` (``videos``) lists the videos in
    the folder. ``progress`` is told the frames done (None: silent); ``out_dir`` defaults to the
    run directory. Returns the files written (videos, then posters and ``keyframes.png``).

    Raises:
        RenderError: a bad option, not a MuJoCo run directory, a video that exists, no GL context,
            ffmpeg failing.
        RunDirError: a damaged run folder (a truncated ``trajectory.npz``, a torn ``summary.json``:
            the file is named), or one in use.
    """
    opts = resolve_options(options, **keywords)
    run_dir = Path(run_dir)
    missing = [f for f in ("scenario.yaml", "summary.json", "trajectory.npz") if not (run_dir / f).is_file()]
    if missing:
        raise RenderError(f"run_dir: {run_dir} is not a run directory (no {', '.join(missing)})")
    run = load_run(run_dir, MujocoRecording.from_saved)
    if run.recording is None:
        raise RenderError(
            f"run_dir: {run_dir} has no recorded qpos ({run.backend} run); render needs a MuJoCo run"
        )
    model = _run_model(run_dir, run)
    if out_dir is not None and Path(out_dir) != run_dir:
        _refuse_existing(Path(out_dir), opts)
        return render_run(run, model, out_dir, opts, progress=progress, overlays=overlays).written
    from mm_mujoco.report.html import write_index
    from mm_mujoco.runs.rundir import RunDir

    # a transaction on the run folder: locked against a run into it, published whole or not at all
    with RunDir(run_dir, update=True) as folder:
        _refuse_existing(folder.stage, opts, shown=run_dir)
        result = render_run(run, model, folder.stage, opts, progress=progress, overlays=overlays)
        record_videos(folder.stage, describe(opts, result))
        write_index(folder.stage)  # the page lists the videos the folder now holds
        folder.commit()
    return [run_dir / path.name for path in result.written]


def render_run(
    run: Run,
    model: Any,
    out_dir: str | Path,
    options: VideoOptions,
    *,
    progress: Progress | None = None,
    overlays: Sequence[Overlay] | None = None,
) -> VideoResult:
    """Render an in-memory MuJoCo Run (``run.recording.qpos``) of ``model`` into ``out_dir``:
    the work of :func:`render_run_dir` (no refusal, no summary update)."""
    check_frame_count(options, run.t_end)
    samples = run_samples(run, model)
    overlays = default_overlays(run.scenario, model, options.trail) if overlays is None else list(overlays)
    with FrameSource(make_drawing(model, run.scenario, options, overlays), options.workers) as source:
        return _render_videos(samples, source, Path(out_dir), options, overlays, progress)


def record_videos(run_dir: Path, entries: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Update ``summary.json``'s ``videos`` with ``entries`` and drop those whose file is gone,
    so the list names exactly the videos in the folder. Returns the new list."""
    path = run_dir / "summary.json"
    summary = json.loads(path.read_text())
    videos = dict(summary.get("videos") or {})
    legacy = summary.pop("video", None)  # the one-entry form of earlier versions
    if isinstance(legacy, dict):
        for name in legacy.get("files", []):
            videos.setdefault(name, {k: v for k, v in legacy.items() if k != "files"})
    videos.update(entries)
    summary["videos"] = {name: info for name, info in sorted(videos.items()) if (run_dir / name).is_file()}
    write_json(path, summary)
    return summary["videos"]
