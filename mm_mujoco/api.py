"""The library entry points the CLI verbs call (and tests call too)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .config import save_scenario
from .errors import ConfigError
from .progress import Progress, run_outcome
from .results import Run, write_run
from .rundir import RunDir
from .scenario import Scenario

if TYPE_CHECKING:
    from .video_options import VideoOptions

BACKENDS = ("ode", "mujoco")


def simulate(
    scenario: Scenario,
    backend: str = "ode",
    *,
    platform: str | None = None,
    progress: Callable[[float], None] | None = None,
    on_sample: Callable[..., None] | None = None,
) -> Run:
    """Run one backend on a resolved scenario and return the in-memory Run (nothing written)."""
    if backend == "ode":
        from .ode import simulate as ode_simulate

        return ode_simulate(scenario, progress=progress)
    if backend == "mujoco":
        from .mujoco_backend import simulate as mj_simulate

        return mj_simulate(scenario, platform=platform, progress=progress, on_sample=on_sample)
    raise ValueError(f"backend: {backend!r} is not one of {', '.join(BACKENDS)}")


def execute(
    scenario: Scenario,
    out_dir: str | Path,
    *,
    backend: str = "ode",
    platform: str | None = None,
    video: VideoOptions | Mapping[str, Any] | None = None,
    figures: bool = True,
    progress: Callable[[float], None] | None = None,
    render_progress: Any = None,
) -> Run:
    """Run a scenario into the run folder ``out_dir``: scenario.yaml, trajectory.npz,
    summary.json, figures/ (and model.xml, video.mp4 for the MuJoCo backend when asked).

    One transaction (:class:`~mm_mujoco.rundir.RunDir`): the folder is locked, every file is
    staged beside it, and the folder is replaced whole once the run has ended with a recorded
    outcome; on any exception or interrupt it is left as it was.

    ``video`` is a :class:`~mm_mujoco.video_options.VideoOptions` (or a mapping of its keywords:
    camera, size, fps, speed, trail, discs, …), checked before anything is written; None for no
    video. ``render_progress`` is told the frames done.

    Raises:
        RunDirError: ``out_dir`` is in use by another run, a file, a non-run folder or read-only.
    """
    if video is not None and backend != "mujoco":
        raise ConfigError("video: needs backend='mujoco'")
    if video is not None:
        from .video_options import resolve_options

        video = resolve_options(video)
    with RunDir(out_dir) as run_dir:
        run = run_into(run_dir.stage, scenario, backend, platform, video, figures, progress, render_progress)
        run_dir.commit()
    return run


def run_into(out: Path, scenario: Scenario, backend: str = "ode", platform: str | None = None,
             video: VideoOptions | Mapping[str, Any] | None = None, figures: bool = True,
             progress: Callable[[float], None] | None = None,
             render_progress: Any = None) -> Run:  # fmt: skip
    """The work of :func:`execute` inside a staging folder ``out`` (a caller's own RunDir). A
    :class:`~mm_mujoco.progress.Progress` as ``progress`` is closed with the run's outcome when
    the simulation ends, and told when the figures start."""
    save_scenario(scenario, out / "scenario.yaml")
    if backend == "mujoco":
        from .mujoco_backend import write_model_xml

        write_model_xml(scenario, out / "model.xml", platform=platform)  # compiles: fails before the run
    if video is not None:
        from .render import simulate_with_video
        from .video_options import resolve_options

        options = resolve_options(video)
        run = simulate_with_video(scenario, out, platform=platform, progress=progress,
                                  render_progress=render_progress, options=options)  # fmt: skip
    else:
        run = simulate(scenario, backend, platform=platform, progress=progress)
    if isinstance(progress, Progress):  # the bar ends with the simulation: its time is the simulation's
        progress.close(run_outcome(run))
    write_run(run, out)
    if figures:
        from .plots import run_figures

        if isinstance(progress, Progress):
            progress.note("drawing the figures")
        run_figures(run, out / "figures")
    from .html_report import write_index

    write_index(out)  # index.html: the outcome, video and figures of the folder at a glance
    return run
