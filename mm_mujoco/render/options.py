"""Video options, checked once: :class:`VideoOptions` and :func:`video_options`.

The command line builds one :class:`VideoOptions` (``mm_mujoco.cli``) and passes it down through
:mod:`mm_mujoco.api` to :mod:`mm_mujoco.render.video`; library callers may give the keywords instead
(:func:`resolve_options`). Errors name the option as the library spells it (``size: …``,
``camera: …``); the command maps those names to its flags (``cli.as_flags``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mm_mujoco.errors import RenderError
from mm_mujoco.render.frames import check_workers
from mm_mujoco.render.scene import GL_BACKENDS, LAYOUTS
from mm_mujoco.sim import names

CAMERAS = names.CAMERAS
DEFAULT_LAYOUT = "split"
DEFAULT_SIZE = (1280, 720)
DEFAULT_FPS = 30
# [sim s per video s] a fixed middle speed for callers that need one (benchmarks); a video's
# default speed is chosen from its run's duration (default_speed)
DEFAULT_SPEED = 4.0
VIDEO_SECONDS = 30.0  # [s] a default video lasts at most this long (default_speed)
VIDEO_MIN_S = 22.5  # [s] and at least this long, for a run longer than VIDEO_SECONDS
_NICE_SPEEDS = (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0)  # × 10^k; neighbours ≤ 1.34× apart
MAX_SIZE = 4096  # [px] per side; far beyond any video player's needs, within llvmpipe's limits
MAX_FRAMES = 108_000  # per video: an hour at 30 fps, a bound that a tiny speed cannot make endless


@dataclass(frozen=True)
class VideoOptions:
    """Validated render options; ``speed`` is simulated seconds per video second (None: chosen
    from the run's duration when rendering, :func:`default_speed`).

    ``layout`` split or inset makes ``video.mp4``; ``single`` makes one ``video-<camera>.mp4``
    per camera in ``cameras``. ``workers`` render processes (1: this process); ``force`` lets
    :func:`render_run_dir` replace existing videos.
    """

    layout: str = DEFAULT_LAYOUT
    cameras: tuple[str, ...] = ()
    size: tuple[int, int] = DEFAULT_SIZE  # (width, height) [px]
    fps: int = DEFAULT_FPS
    speed: float | None = None
    trail: bool = True
    discs: bool = False
    gl: str | None = None
    workers: int = 1
    force: bool = False

    @property
    def frame_dt(self) -> float:
        """Simulated time between two frames [s] (the speed chosen: :meth:`for_duration`)."""
        if self.speed is None:
            raise RenderError("speed: not chosen yet; VideoOptions.for_duration(run duration) chooses it")
        return self.speed / self.fps

    def for_duration(self, duration: float) -> VideoOptions:
        """These options for a run of ``duration`` simulated seconds: the speed given, else
        :func:`default_speed`."""
        return self if self.speed is not None else replace(self, speed=default_speed(duration))

    def videos(self) -> list[str]:
        """The video files these options write, one per layout drawn."""
        if self.layout == "single":
            return [f"video-{camera}.mp4" for camera in self.cameras]
        return ["video.mp4"]

    def posters(self) -> list[str]:
        if self.layout == "single":
            return [f"poster-{camera}.png" for camera in self.cameras]
        return ["poster.png"]

    def stills(self) -> list[str]:
        """Posters, and keyframes.png with the layout video."""
        return self.posters() + ([] if self.layout == "single" else ["keyframes.png"])


def parse_size(text: str | Sequence[int]) -> tuple[int, int]:
    """``"1280x720"`` (or a (w, h) pair) → (1280, 720); even sides from 16 to 4096 px (yuv420p)."""
    if isinstance(text, str):
        parts = text.lower().replace("×", "x").split("x")
        try:
            w, h = (int(p) for p in parts)
        except ValueError:
            raise RenderError(f"size: {text!r} is not WIDTHxHEIGHT, e.g. 1280x720") from None
    else:
        try:
            w, h = (int(v) for v in text)
        except (TypeError, ValueError):
            raise RenderError(f"size: {text!r} is not a (width, height) pair") from None
    for side in (w, h):
        if not 16 <= side <= MAX_SIZE or side % 2:
            raise RenderError(f"size: {w}x{h} needs even sides from 16 to {MAX_SIZE} px (H.264 yuv420p)")
    return w, h


def check_cameras(camera: str | Iterable[str]) -> tuple[str, ...]:
    """The camera names, each one of :data:`CAMERAS`, no repeats, at least one."""
    chosen = (camera,) if isinstance(camera, str) else tuple(camera)
    if not chosen:
        raise RenderError(f"camera: give at least one of {', '.join(CAMERAS)}")
    for name in chosen:
        if name not in CAMERAS:
            raise RenderError(f"camera: {name!r} is not one of {', '.join(CAMERAS)}")
    if len(set(chosen)) != len(chosen):
        raise RenderError(f"camera: {', '.join(chosen)} names a camera twice")
    return chosen


def _check_layout(layout: str | None, camera: str | Iterable[str] | None) -> tuple[str, tuple[str, ...]]:
    """(layout, cameras): ``camera`` alone means single-camera videos."""
    if layout is None:
        layout = "single" if camera is not None else DEFAULT_LAYOUT
    if layout not in LAYOUTS:
        raise RenderError(f"layout: {layout!r} is not one of {', '.join(LAYOUTS)}")
    if layout != "single":
        if camera is not None:
            raise RenderError(f"camera: names single-camera videos; layout={layout!r} draws "
                              "overview and chase together (drop one of the two)")  # fmt: skip
        return layout, ()
    return layout, check_cameras((names.OVERVIEW,) if camera is None else camera)


def video_options(
    *,
    layout: str | None = None,
    camera: str | Iterable[str] | None = None,
    size: str | Sequence[int] = DEFAULT_SIZE,
    fps: int = DEFAULT_FPS,
    speed: float | None = None,
    trail: bool = True,
    discs: bool = False,
    gl: str | None = None,
    workers: int | None = 1,
    force: bool = False,
) -> VideoOptions:
    """Check every option up front (before any simulation); RenderError names the bad one.

    ``camera`` without ``layout`` means ``layout="single"``; ``workers`` None means one per
    available core; ``speed`` None means a 20–30 s video of the run (:func:`default_speed`).
    """
    if isinstance(fps, bool) or not isinstance(fps, (int, np.integer)) or not 1 <= fps <= 240:
        raise RenderError(f"fps: {fps!r} is not a whole number of frames per second in 1..240")
    if speed is not None and (
        isinstance(speed, bool)
        or not isinstance(speed, (int, float))
        or not math.isfinite(speed)
        or speed <= 0
    ):
        raise RenderError(f"speed: {speed!r} is not a positive number of sim seconds per second")
    if gl is not None and gl not in GL_BACKENDS:
        raise RenderError(f"gl: {gl!r} is not one of {', '.join(GL_BACKENDS)}")
    layout, cameras = _check_layout(layout, camera)
    return VideoOptions(
        layout=layout, cameras=cameras, size=parse_size(size), fps=int(fps),
        speed=None if speed is None else float(speed), trail=bool(trail), discs=bool(discs), gl=gl,
        workers=check_workers(workers), force=bool(force),
    )  # fmt: skip


def default_speed(duration: float) -> float:
    """The speed [sim s per video s] of a video of a run of ``duration`` simulated seconds when
    none is given: the smallest round value (1, 1.25, 1.5, 2, 2.5, 3, 4, 5, 6, 8 × 10^k) that
    makes the video at most :data:`VIDEO_SECONDS` long, so it lasts :data:`VIDEO_MIN_S` to 30 s
    (neighbouring values are at most 1.34× apart); real time (1) for a run shorter than that,
    whose video is as long as the run."""
    need = duration / VIDEO_SECONDS
    if not need > 1.0:  # also NaN and 0: real time
        return 1.0
    scale = 10.0 ** math.floor(math.log10(need))
    for nice in _NICE_SPEEDS:
        if nice * scale >= need * (1.0 - 1e-12):
            return nice * scale
    return 10.0 * scale


def check_frame_count(options: VideoOptions, duration: float) -> int:
    """Frames a video of ``duration`` simulated seconds gets; RenderError past :data:`MAX_FRAMES`
    (``speed=1e-300`` would otherwise render for ever)."""
    options = options.for_duration(duration)
    frames = duration / options.frame_dt + 1.0
    if not frames <= MAX_FRAMES:
        raise RenderError(
            f"speed: {options.speed:g} sim s per video s at {options.fps} fps gives {frames:.3g} "
            f"frames for {duration:g} s; at most {MAX_FRAMES} (raise the speed)"
        )
    return int(frames)


def resolve_options(options: VideoOptions | Mapping[str, Any] | None, **keywords: Any) -> VideoOptions:
    """``options`` as given (a :class:`VideoOptions`), or built from a mapping or ``keywords`` by
    :func:`video_options`; both a VideoOptions and keywords is a RenderError (one source only)."""
    if isinstance(options, VideoOptions):
        if keywords:
            raise RenderError(f"options: give VideoOptions or keywords ({', '.join(keywords)}), not both")
        return options
    return video_options(**{**(options or {}), **keywords})
