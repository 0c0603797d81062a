"""The library entry points the CLI verbs call (and tests call too)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .results import Run, prepare_run_dir, write_run
from .scenario import Scenario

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
    video: dict[str, Any] | None = None,
    figures: bool = True,
    progress: Callable[[float], None] | None = None,
) -> Run:
    """Run a scenario into a run directory: scenario.yaml first, then trajectory.npz,
    summary.json, figures/ (and model.xml, video.mp4 for the MuJoCo backend when asked).

    ``video`` holds render options (camera, size, fps, speed, trail, discs); None for no video.
    """
    out = prepare_run_dir(out_dir, scenario)
    if video is not None:
        if backend != "mujoco":
            raise ConfigError("video: needs backend='mujoco'")
        from .render import simulate_with_video

        run = simulate_with_video(scenario, out, platform=platform, progress=progress, **video)
    else:
        run = simulate(scenario, backend, platform=platform, progress=progress)
    if backend == "mujoco":
        from .mujoco_backend import write_model_xml

        write_model_xml(scenario, out / "model.xml", platform=platform)
    write_run(run, out)
    if figures:
        from .plots import run_figures

        run_figures(run, out / "figures")
    return run
