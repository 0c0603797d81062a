"""The library entry points the CLI verbs call (and tests call too)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mm_mujoco.config.load import save_scenario
from mm_mujoco.errors import ConfigError
from mm_mujoco.registry import Registry
from mm_mujoco.runs.progress import Progress, run_outcome
from mm_mujoco.runs.results import Recording, Run, write_run
from mm_mujoco.runs.results import load_run as read_run
from mm_mujoco.runs.rundir import RunDir
from mm_mujoco.scenario import Scenario

if TYPE_CHECKING:
    from typing import TypeAlias

    from mm_mujoco.render.options import VideoOptions
    from mm_mujoco.sim.platforms import Platform

    #: a platform object, its name, or None for the scenario's ``mujoco.platform``
    PlatformChoice: TypeAlias = "Platform | str | None"

class Backend:
    """One way to run a scenario (``--backend``): its name, how it simulates, what it writes beside
    the run and how it reads its own recording back."""

    name: str = ""
    #: whether a video can be rendered from its runs (it records the MuJoCo state)
    has_video: bool = False

    def simulate(self, scenario: Scenario, *, platform: PlatformChoice = None,
                 progress: Callable[[float], None] | None = None,
                 on_sample: Callable[..., None] | None = None) -> Run:  # fmt: skip
        raise NotImplementedError

    def prepare(self, scenario: Scenario, out: Path, platform: PlatformChoice = None) -> None:
        """Write what the run folder holds before the run (nothing by default)."""

    def read_recording(self, arrays: dict[str, Any], summary: dict[str, Any]) -> Recording | None:
        """The backend's own recording of a loaded run (None: it has none)."""
        return None


class OdeBackend(Backend):
    """The ideal model, system (2), by a stiff solver."""

    name = "ode"

    def simulate(self, scenario: Scenario, *, platform: PlatformChoice = None,
                 progress: Callable[[float], None] | None = None,
                 on_sample: Callable[..., None] | None = None) -> Run:  # fmt: skip
        from mm_mujoco.ode.backend import simulate

        return simulate(scenario, progress=progress)


class MujocoBackend(Backend):
    """MuJoCo physics on a platform (``mujoco.platform``)."""

    name = "mujoco"
    has_video = True

    def simulate(self, scenario: Scenario, *, platform: PlatformChoice = None,
                 progress: Callable[[float], None] | None = None,
                 on_sample: Callable[..., None] | None = None) -> Run:  # fmt: skip
        from mm_mujoco.sim.backend import simulate

        return simulate(scenario, platform=platform, progress=progress, on_sample=on_sample)

    def prepare(self, scenario: Scenario, out: Path, platform: PlatformChoice = None) -> None:
        from mm_mujoco.sim.backend import write_model_xml

        write_model_xml(scenario, out / "model.xml", platform=platform)  # compiles: fails before the run

    def read_recording(self, arrays: dict[str, Any], summary: dict[str, Any]) -> Recording | None:
        from mm_mujoco.sim.recording import MujocoRecording

        return MujocoRecording.from_saved(arrays, summary)


BACKENDS: Registry[Backend] = Registry("backend", [OdeBackend(), MujocoBackend()])


def check_names(scenario: Scenario) -> Scenario:
    """Resolve the names a scenario carries that config leaves to the layers above it (the MuJoCo
    platform), so a bad one is refused before any work: a ConfigError naming the field."""
    from mm_mujoco.sim.platforms import get_platform

    get_platform(scenario.mujoco.platform)
    return scenario


def load_run(run_dir: str | Path) -> Run:
    """Read a run folder back into a :class:`Run`, with its backend's recording."""
    import json

    summary = json.loads((Path(run_dir) / "summary.json").read_text())
    backend = BACKENDS.get(summary.get("backend"), "summary.json: backend")
    return read_run(run_dir, backend.read_recording)


def simulate(
    scenario: Scenario,
    backend: str | Backend = "ode",
    *,
    platform: PlatformChoice = None,
    progress: Callable[[float], None] | None = None,
    on_sample: Callable[..., None] | None = None,
) -> Run:
    """Run one backend on a resolved scenario and return the in-memory Run (nothing written)."""
    return _backend(backend).simulate(scenario, platform=platform, progress=progress, on_sample=on_sample)


def _backend(backend: str | Backend) -> Backend:
    return backend if isinstance(backend, Backend) else BACKENDS.get(backend)


def execute(
    scenario: Scenario,
    out_dir: str | Path,
    *,
    backend: str | Backend = "ode",
    platform: PlatformChoice = None,
    video: VideoOptions | Mapping[str, Any] | None = None,
    figures: bool = True,
    progress: Callable[[float], None] | None = None,
    render_progress: Any = None,
) -> Run:
    """Run a scenario into the run folder ``out_dir``: scenario.yaml, trajectory.npz,
    summary.json, figures/ (and model.xml, video.mp4 for the MuJoCo backend when asked).

    One transaction (:class:`~mm_mujoco.runs.rundir.RunDir`): the folder is locked, every file is
    staged beside it, and the folder is replaced whole once the run has ended with a recorded
    outcome; on any exception or interrupt it is left as it was.

    ``video`` is a :class:`~mm_mujoco.render.options.VideoOptions` (or a mapping of its keywords:
    camera, size, fps, speed, trail, discs, …), checked before anything is written; None for no
    video. ``render_progress`` is told the frames done.

    Raises:
        RunDirError: ``out_dir`` is in use by another run, a file, a non-run folder or read-only.
    """
    if video is not None and not _backend(backend).has_video:
        raise ConfigError("video: needs backend='mujoco'")
    if video is not None:
        from mm_mujoco.render.options import resolve_options

        video = resolve_options(video)
    with RunDir(out_dir) as run_dir:
        run = run_into(run_dir.stage, scenario, backend, platform, video, figures, progress, render_progress)
        run_dir.commit()
    return run


def run_into(out: Path, scenario: Scenario, backend: str | Backend = "ode", platform: PlatformChoice = None,
             video: VideoOptions | Mapping[str, Any] | None = None, figures: bool = True,
             progress: Callable[[float], None] | None = None,
             render_progress: Any = None) -> Run:  # fmt: skip
    """The work of :func:`execute` inside a staging folder ``out`` (a caller's own RunDir). A
    :class:`~mm_mujoco.runs.progress.Progress` as ``progress`` is closed with the run's outcome when
    the simulation ends, and told when the figures start."""
    save_scenario(scenario, out / "scenario.yaml")
    _backend(backend).prepare(scenario, out, platform)
    if video is not None:
        from mm_mujoco.render.options import resolve_options
        from mm_mujoco.render.video import simulate_with_video

        options = resolve_options(video)
        run = simulate_with_video(scenario, out, platform=platform, progress=progress,
                                  render_progress=render_progress, options=options)  # fmt: skip
    else:
        run = simulate(scenario, backend, platform=platform, progress=progress)
    if isinstance(progress, Progress):  # the bar ends with the simulation: its time is the simulation's
        progress.close(run_outcome(run))
    write_run(run, out)
    if figures:
        from mm_mujoco.report.plots import run_figures

        if isinstance(progress, Progress):
            progress.note("drawing the figures")
        run_figures(run, out / "figures")
    from mm_mujoco.report.html import write_index

    write_index(out)  # index.html: the outcome, video and figures of the folder at a glance
    return run
