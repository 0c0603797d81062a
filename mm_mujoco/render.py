"""Offscreen rendering of MuJoCo runs to H.264 mp4, headless (EGL or OSMesa).

Two entry points give the same frames: :func:`simulate_with_video` renders while the MuJoCo backend
simulates (from its ``on_sample`` hook), :func:`render_run_dir` renders a finished run directory from
its recorded ``qpos``. Either way each frame is drawn from a private ``MjData`` whose ``qpos`` is set
from the sample and whose kinematics are recomputed, so rendering never touches the simulation's data.

Frame k shows the first sample at or after simulated time k·speed/fps (duplicated when samples are
sparser than frames), plus one last frame at the final sample. Overlays are drawn in the 3D scene,
nothing is painted over pixels: the model's target disc (a user geom when the model has none), the
end-effector trail as line geoms appended to the ``mjvScene``, the protective discs (Sec. III-B,
centred on the body points of eqs (3)–(4)) by showing the model's hidden disc geom group, and a
text overlay (t, distance to target, v0) drawn by ``mjr_overlay`` into the same framebuffer
before read-back. Pixels go bottom-up straight to ffmpeg (``-vf vflip``) through a writer thread,
so H.264 encoding runs beside rendering.

Outputs in the run directory: ``video.mp4`` (first camera; ``video-<camera>.mp4`` for each further
camera), ``poster.png`` (the first camera's last frame) and ``keyframes.png`` (the whole path with
robot snapshots from the ``overview`` camera, like the paper's Fig. 2).
"""

from __future__ import annotations

import contextlib
import copy
import importlib
import math
import os
import queue
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from . import names
from .errors import RenderError
from .results import Run, load_run
from .rundir import atomic_file, temporary_name
from .scenario import Scenario

CAMERAS = names.CAMERAS
GL_BACKENDS = ("egl", "osmesa")
MAX_FRAMES = 108_000  # per camera: an hour of video at 30 fps
DEFAULT_SIZE = (1280, 720)
DEFAULT_FPS = 30
# [sim s per video s]: the bundled paper run arrives at t ≈ 80–130 s, a 20–33 s video
DEFAULT_SPEED = 4.0
MAX_SIZE = 4096  # [px] per side; far beyond any video player's needs, within llvmpipe's limits
KEYFRAME_CAMERA = names.OVERVIEW
V0_SENSOR = names.REAR_AXLE_VEL  # the velocimeter the MuJoCo backend reads v0 from (x component)
GHOST_ALPHA = 0.35  # opacity of the earlier robot snapshots in keyframes.png
# ultrafast: the cheapest H.264 encoding leaves the CPU to llvmpipe (paper video: 2 MB, 24 s of 720p)
X264 = ["-preset", "ultrafast", "-crf", "20", "-movflags", "+faststart"]
_TRAIL_CAP = 4000  # at most this many trail segments (user geoms) per frame
_TRAIL_STEP = 0.002  # trail point spacing, × the workspace's larger side
_TRAIL_WIDTH = 1 / 240  # trail line width [px] per pixel of frame height
_QUEUE_FRAMES = 8  # frames buffered between the renderer and each encoder

_TARGET_RGBA = np.array([0.2, 0.85, 0.25, 0.55], np.float32)
_TRAIL_RGBA = np.array([0.85, 0.1, 0.75, 1.0], np.float32)


# ---------------------------------------------------------------------------------------------
# options
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VideoOptions:
    """Validated render options; ``speed`` is simulated seconds per video second."""

    cameras: tuple[str, ...] = (names.OVERVIEW,)
    size: tuple[int, int] = DEFAULT_SIZE  # (width, height) [px]
    fps: int = DEFAULT_FPS
    speed: float = DEFAULT_SPEED
    trail: bool = True
    discs: bool = False
    gl: str | None = None

    @property
    def frame_dt(self) -> float:
        """Simulated time between two frames [s]."""
        return self.speed / self.fps


def parse_size(text: str | Sequence[int]) -> tuple[int, int]:
    """``"1280x720"`` (or a (w, h) pair) → (1280, 720); even sides from 16 to 4096 px (yuv420p)."""
    if isinstance(text, str):
        parts = text.lower().replace("×", "x").split("x")
        try:
            w, h = (int(p) for p in parts)
        except ValueError:
            raise RenderError(f"--size: {text!r} is not WIDTHxHEIGHT, e.g. 1280x720") from None
    else:
        try:
            w, h = (int(v) for v in text)
        except (TypeError, ValueError):
            raise RenderError(f"--size: {text!r} is not a (width, height) pair") from None
    for side in (w, h):
        if not 16 <= side <= MAX_SIZE or side % 2:
            raise RenderError(f"--size: {w}x{h} needs even sides from 16 to {MAX_SIZE} px (H.264 yuv420p)")
    return w, h


def check_cameras(camera: str | Iterable[str]) -> tuple[str, ...]:
    """The camera names, each one of :data:`CAMERAS`, no repeats, at least one."""
    names = (camera,) if isinstance(camera, str) else tuple(camera)
    if not names:
        raise RenderError(f"--camera: give at least one of {', '.join(CAMERAS)}")
    for name in names:
        if name not in CAMERAS:
            raise RenderError(f"--camera: {name!r} is not one of {', '.join(CAMERAS)}")
    if len(set(names)) != len(names):
        raise RenderError(f"--camera: {', '.join(names)} names a camera twice")
    return names


def video_options(
    *,
    camera: str | Iterable[str] = (names.OVERVIEW,),
    size: str | Sequence[int] = DEFAULT_SIZE,
    fps: int = DEFAULT_FPS,
    speed: float | None = None,
    trail: bool = True,
    discs: bool = False,
    gl: str | None = None,
) -> VideoOptions:
    """Check every option up front (before any simulation); RenderError names the bad one."""
    if isinstance(fps, bool) or not isinstance(fps, (int, np.integer)) or not 1 <= fps <= 240:
        raise RenderError(f"--fps: {fps!r} is not a whole number of frames per second in 1..240")
    speed = DEFAULT_SPEED if speed is None else speed
    if not isinstance(speed, (int, float)) or not math.isfinite(speed) or speed <= 0:
        raise RenderError(f"--speed: {speed!r} is not a positive number of sim seconds per second")
    if gl is not None and gl not in GL_BACKENDS:
        raise RenderError(f"gl: {gl!r} is not one of {', '.join(GL_BACKENDS)}")
    return VideoOptions(
        cameras=check_cameras(camera), size=parse_size(size), fps=int(fps), speed=float(speed),
        trail=bool(trail), discs=bool(discs), gl=gl,
    )  # fmt: skip


def check_frame_count(options: VideoOptions, duration: float) -> int:
    """Frames a video of ``duration`` simulated seconds gets; RenderError past :data:`MAX_FRAMES`
    (``--speed 1e-300`` would otherwise render for ever)."""
    frames = duration / options.frame_dt + 1.0
    if not frames <= MAX_FRAMES:
        raise RenderError(
            f"--speed: {options.speed:g} sim s per video s at {options.fps} fps gives {frames:.3g} "
            f"frames for {duration:g} s; at most {MAX_FRAMES} (raise --speed)"
        )
    return int(frames)


def video_paths(out_dir: Path, cameras: Sequence[str]) -> list[Path]:
    """``video.mp4`` for the first camera, ``video-<camera>.mp4`` for each further one."""
    return [out_dir / ("video.mp4" if i == 0 else f"video-{c}.mp4") for i, c in enumerate(cameras)]


def frames_due(t: float, frames_done: int, frame_dt: float) -> int:
    """How many frames are due at a sample at time ``t`` [s] (frame k at k·frame_dt), given
    ``frames_done`` already written. A relative tolerance absorbs the float error of sample times.
    """
    due = math.floor(t / frame_dt * (1.0 + 1e-12) + 1e-9) + 1
    return max(due - frames_done, 0)


def progress_enabled() -> bool:
    """Progress bars only on a terminal, never in CI."""
    return sys.stderr.isatty() and not os.environ.get("CI")


# ---------------------------------------------------------------------------------------------
# GL context
# ---------------------------------------------------------------------------------------------


def _gl_order(gl: str | None) -> list[str]:
    """The backends to try: ``gl`` alone when given, else MUJOCO_GL first, then the other."""
    if gl is not None:
        return [gl]
    chosen = os.environ.get("MUJOCO_GL", "egl").strip().lower()
    if chosen not in GL_BACKENDS:
        raise RenderError(f"MUJOCO_GL: {chosen!r} cannot render headless; choose MUJOCO_GL=egl|osmesa")
    return [chosen] + [b for b in GL_BACKENDS if b != chosen]


def make_gl_context(width: int, height: int, gl: str | None = None) -> tuple[Any, str]:
    """A current offscreen GL context and the backend that made it.

    PyOpenGL binds one platform per process (the first that mujoco or we import), so a fallback
    to the other backend only works when nothing has rendered yet.

    Raises:
        RenderError: no backend could make a context (one line: each backend tried and why).
    """
    errors = []
    for backend in _gl_order(gl):
        try:
            context = importlib.import_module(f"mujoco.{backend}").GLContext(width, height)
            context.make_current()
            return context, backend
        except Exception as exc:  # noqa: BLE001 — any failure here means "this backend cannot"
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            errors.append(f"{backend} ({reason[:160]})")
    raise RenderError(
        f"no OpenGL context: tried {'; '.join(errors)}; choose a backend with MUJOCO_GL=egl|osmesa "
        "set before start (EGL needs libegl1 + libgl1-mesa-dri, OSMesa needs libosmesa6)"
    )


# ---------------------------------------------------------------------------------------------
# one offscreen renderer: context, scene, overlays
# ---------------------------------------------------------------------------------------------


def _font_scale(height: int) -> int:
    import mujoco

    """Text size for a frame height: 50 % of MuJoCo's base font up to 240 px, then larger."""
    scale = mujoco.mjtFontScale
    for limit, value in ((240, scale.mjFONTSCALE_50), (360, scale.mjFONTSCALE_100),
                         (800, scale.mjFONTSCALE_150), (1200, scale.mjFONTSCALE_200)):  # fmt: skip
        if height <= limit:
            return int(value)
    return int(scale.mjFONTSCALE_250)


class FrameRenderer:
    """Renders one model offscreen from a private MjData: set a qpos, add overlays, draw.

    The model is copied (its offscreen buffer enlarged to ``size`` when needed), so the caller's
    model and data are only read.
    """

    def __init__(
        self, model: Any, size: tuple[int, int], *, gl: str | None = None, extra_geoms: int = 0
    ) -> None:
        import mujoco

        self._mj = mujoco
        self.width, self.height = size
        self.model = copy.copy(model)
        vis = self.model.vis.global_
        vis.offwidth, vis.offheight = max(vis.offwidth, self.width), max(vis.offheight, self.height)
        self.data = mujoco.MjData(self.model)
        self._gl, self.gl_backend = make_gl_context(self.width, self.height, gl)
        self._context = mujoco.MjrContext(self.model, _font_scale(self.height))
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self.scene = mujoco.MjvScene(self.model, maxgeom=2 * self.model.ngeom + extra_geoms + 16)
        self.option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.set_qpos(self.model.qpos0)

    def camera_id(self, name: str) -> int:
        cam = self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_CAMERA, name)
        if cam < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise RenderError(f"--camera: the model has no camera {name!r} (it has {names})")
        return cam

    def set_qpos(self, qpos: np.ndarray) -> None:
        """Pose the private data: positions, then what drawing needs (frames, COMs, cameras)."""
        mj = self._mj
        self.data.qpos[:] = qpos
        mj.mj_kinematics(self.model, self.data)
        mj.mj_comPos(self.model, self.data)
        mj.mj_camlight(self.model, self.data)

    def update_scene(self, camera: int, catmask: int | None = None) -> None:
        """Rebuild the scene's model geoms for a fixed camera (clears earlier user geoms)."""
        mj = self._mj
        self._camera.fixedcamid = camera
        catmask = int(mj.mjtCatBit.mjCAT_ALL) if catmask is None else catmask
        mj.mjv_updateScene(self.model, self.data, self.option, None, self._camera, catmask,
                           self.scene)  # fmt: skip

    def add_ghost(self, alpha: float) -> None:
        """Append the robot's geoms at the current pose, translucent (keyframe snapshots)."""
        mj = self._mj
        first = self.scene.ngeom
        mj.mjv_addGeoms(self.model, self.data, self.option, self._perturb,
                        int(mj.mjtCatBit.mjCAT_DYNAMIC), self.scene)  # fmt: skip
        for j in range(first, self.scene.ngeom):
            self.scene.geoms[j].rgba[3] *= alpha

    def _next_geom(self) -> Any:
        if self.scene.ngeom >= self.scene.maxgeom:
            raise RenderError(f"scene: more than {self.scene.maxgeom} geoms to draw")
        geom = self.scene.geoms[self.scene.ngeom]
        self.scene.ngeom += 1
        return geom

    def add_disc(self, centre: Sequence[float], radius: float, z: float, rgba: np.ndarray) -> None:
        """A flat translucent cylinder of ``radius`` [m] centred at (x, y, z)."""
        mj = self._mj
        size = np.array([radius, 0.005, 0.0])
        pos = np.array([centre[0], centre[1], z])
        mj.mjv_initGeom(self._next_geom(), mj.mjtGeom.mjGEOM_CYLINDER, size, pos,
                        np.eye(3).ravel(), rgba)  # fmt: skip

    def add_polyline(self, points: np.ndarray, width: float, rgba: np.ndarray) -> None:
        """Line segments ``width`` pixels wide joining consecutive (x, y, z) points [m].

        Lines rather than capsules: a capsule is ~10³ triangles, and 700 of them tripled the
        frame time on llvmpipe.
        """
        mj = self._mj
        line = mj.mjtGeom.mjGEOM_LINE
        for a, b in zip(points[:-1], points[1:], strict=True):
            geom = self._next_geom()
            mj.mjv_initGeom(geom, line, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
            mj.mjv_connector(geom, line, width, a, b)

    def draw(self, overlay: tuple[str, str] | None = None) -> np.ndarray:
        """Render the scene (and the text overlay) and read the pixels back, bottom row first."""
        mj = self._mj
        self._gl.make_current()
        mj.mjr_render(self._rect, self.scene, self._context)
        if overlay is not None:
            mj.mjr_overlay(mj.mjtFont.mjFONT_NORMAL, mj.mjtGridPos.mjGRID_TOPLEFT, self._rect,
                           overlay[0], overlay[1], self._context)  # fmt: skip
        pixels = np.empty((self.height, self.width, 3), np.uint8)
        mj.mjr_readPixels(pixels, None, self._rect, self._context)
        return pixels

    def segmentation(self) -> np.ndarray:
        """(h, w) geom id per pixel for the current scene (−1 for background), top row first."""
        mj = self._mj
        flags = self.scene.flags
        saved = flags.copy()
        flags[mj.mjtRndFlag.mjRND_SEGMENT] = 1
        flags[mj.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            pixels = self.draw().astype(np.int64)
        finally:
            flags[:] = saved
        colour_id = pixels[..., 0] + 256 * pixels[..., 1] + 65536 * pixels[..., 2]
        lookup = np.full(self.scene.ngeom + 1, -1, np.int64)  # colour id = segid + 1, 0 = none
        for j in range(self.scene.ngeom):
            geom = self.scene.geoms[j]
            if geom.segid >= 0 and geom.objtype == mj.mjtObj.mjOBJ_GEOM:
                lookup[geom.segid + 1] = geom.objid
        return np.flipud(lookup[colour_id.clip(0, self.scene.ngeom)])

    def close(self) -> None:
        if self._context is not None:
            self._gl.make_current()
            self._context.free()
            self._context = None
            self._gl.free()

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------------------------
# encoding
# ---------------------------------------------------------------------------------------------


class Mp4Writer:
    """H.264/yuv420p mp4 through imageio-ffmpeg's ffmpeg, fed by a thread from a bounded queue.

    Frames arrive bottom row first (as ``mjr_readPixels`` gives them); ffmpeg flips them.
    """

    def __init__(self, path: Path, size: tuple[int, int], fps: int) -> None:
        import imageio_ffmpeg

        self.path = path
        self._tmp = temporary_name(path)  # renamed to path once complete: never a truncated video.mp4
        self._writer = imageio_ffmpeg.write_frames(
            str(self._tmp), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=None,
            macro_block_size=2, ffmpeg_log_level="error", output_params=["-vf", "vflip", *X264],
        )  # fmt: skip
        self._writer.send(None)  # starts ffmpeg
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue(maxsize=_QUEUE_FRAMES)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, name=f"mp4:{path.name}", daemon=True)
        self._thread.start()
        self._closed = False
        self.frames = 0

    def _drain(self) -> None:
        while (frame := self._queue.get()) is not None:
            if self._error is None:
                try:
                    self._writer.send(frame)
                except BaseException as exc:  # noqa: BLE001 — re-raised in the caller's thread
                    self._error = exc

    def write(self, frame: np.ndarray, repeat: int = 1) -> None:
        if self._error is not None:
            raise RenderError(f"video: ffmpeg failed writing {self.path.name}: {self._error}")
        for _ in range(repeat):
            self._queue.put(frame)
        self.frames += repeat

    def close(self) -> None:
        """Flush the queue and finish the file; raises RenderError if ffmpeg failed."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(None)
        self._thread.join()
        try:
            self._writer.close()
        except Exception as exc:  # noqa: BLE001
            self._error = self._error or exc
        if self._error is not None:
            self._tmp.unlink(missing_ok=True)
            raise RenderError(f"video: ffmpeg failed writing {self.path.name}: {self._error}")
        os.replace(self._tmp, self.path)

    def abort(self) -> None:
        """Stop ffmpeg and delete the unfinished file (an error or interrupt mid-video)."""
        self._error = self._error or RenderError("aborted")
        with contextlib.suppress(RenderError):
            self.close()


def _write_png(path: Path, image: np.ndarray) -> Path:
    import imageio.v3 as iio

    with atomic_file(path) as tmp:
        iio.imwrite(tmp, image)
    return path


# ---------------------------------------------------------------------------------------------
# the recorder shared by both entry points
# ---------------------------------------------------------------------------------------------


class VideoRecorder:
    """Turns a sequence of samples (t, qpos, v0) into the videos, the poster and the keyframes.

    Fed identically during a run and from a run directory, which is what makes the frames equal.
    """

    def __init__(
        self, scenario: Scenario, out_dir: str | Path, options: VideoOptions, *,
        total_frames: int | None = None, progress: bool = False,
    ) -> None:  # fmt: skip
        self.scenario = scenario
        self.out_dir = Path(out_dir)
        self.options = options
        self.paths = video_paths(self.out_dir, options.cameras)
        self.renderer: FrameRenderer | None = None
        self._writers: list[Mp4Writer] = []
        self._cams: list[int] = []
        self._ee_site = -1
        self._has_target = False
        self.qpos: list[np.ndarray] = []
        self.times: list[float] = []
        self.v0: list[float | None] = []
        self.ee: list[np.ndarray] = []  # end-effector (x, y, z) per sample [m]
        self._trail: list[np.ndarray] = []
        self._trail_step = _TRAIL_STEP * float(np.max(scenario.workspace))  # [m]
        self._rendered_index = -1
        self._last_frame: np.ndarray | None = None
        self.frames = 0
        # wall time [s] per phase: GL + encoder start, per-sample rendering, encoder flush, stills
        self.timings = {"setup_s": 0.0, "frames_s": 0.0, "flush_s": 0.0, "stills_s": 0.0}
        self.written: list[Path] = []
        self._bar = None
        if progress and progress_enabled():
            from tqdm import tqdm

            self._bar = tqdm(total=total_frames, unit="frame", desc="render", leave=False)

    def open(self, model: Any) -> None:
        """Make the GL context for ``model``, check its names, start one encoder per camera."""
        import mujoco

        start = time.perf_counter()
        w, h = self.options.size
        trail = _TRAIL_CAP if self.options.trail else 0
        self.renderer = FrameRenderer(model, (w, h), gl=self.options.gl, extra_geoms=trail + 1)
        self._cams = [self.renderer.camera_id(name) for name in self.options.cameras]
        self.renderer.camera_id(KEYFRAME_CAMERA)
        self._ee_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, names.EE)
        if self._ee_site < 0:
            raise RenderError("model: no site 'ee' (the end-effector) to draw the trail from")
        self._has_target = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, names.TARGET) >= 0
        if self.options.discs:
            from .mjcf import DISC_GROUP

            self.renderer.option.geomgroup[DISC_GROUP] = 1
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._writers = [Mp4Writer(p, (w, h), self.options.fps) for p in self.paths]
        self.timings["setup_s"] += time.perf_counter() - start

    # ---- per sample ------------------------------------------------------------------------

    def sample(self, t: float, qpos: np.ndarray, v0: float | None = None) -> None:
        """Record one sample (time [s], qpos, rear-axle speed [m/s]) and render the frames due."""
        start = time.perf_counter()
        renderer = self.renderer
        if renderer is None:
            raise RuntimeError("VideoRecorder.open(model) comes before the first sample")
        qpos = np.array(qpos, dtype=float)
        renderer.set_qpos(qpos)
        ee = renderer.data.site_xpos[self._ee_site].copy()
        self.qpos.append(qpos)
        self.times.append(float(t))
        self.v0.append(None if v0 is None else float(v0))
        self.ee.append(ee)
        if not self._trail or np.hypot(*(ee[:2] - self._trail[-1][:2])) >= self._trail_step:
            self._trail.append(ee)
            if len(self._trail) > _TRAIL_CAP:
                self._trail = self._trail[::2]  # thin deterministically, keep the whole span
        due = frames_due(t, self.frames, self.options.frame_dt)
        if due:
            self._render(len(self.qpos) - 1, due)
        self.timings["frames_s"] += time.perf_counter() - start

    def _render(self, index: int, repeat: int) -> None:
        renderer = self.renderer
        assert renderer is not None
        for k, (cam, writer) in enumerate(zip(self._cams, self._writers, strict=True)):
            renderer.update_scene(cam)
            self._add_overlays(index)
            frame = renderer.draw(self._text(index))
            writer.write(frame, repeat)
            if k == 0:
                self._last_frame = frame
        self._rendered_index = index
        self.frames += repeat
        if self._bar is not None:
            self._bar.update(repeat)

    def _add_overlays(self, index: int) -> None:
        """Scene geoms: the target disc (when the model has none), the end-effector trail."""
        renderer = self.renderer
        assert renderer is not None
        sc = self.scenario
        if not self._has_target:
            renderer.add_disc(sc.target_center, sc.target_radius, 0.01, _TARGET_RGBA)
        if self.options.trail and self._trail:
            path = np.array([*self._trail, self.ee[index]])
            width = max(2.0, _TRAIL_WIDTH * renderer.height)
            renderer.add_polyline(path, width, _TRAIL_RGBA)

    def _text(self, index: int) -> tuple[str, str]:
        """The text overlay: t, end-effector distance to the target centre, v0."""
        distance = float(np.hypot(*(self.ee[index][:2] - self.scenario.target_center)))
        labels = ["t", "distance to target"]
        values = [f"{self.times[index]:.2f} s", f"{distance:.2f} m"]
        v0 = self.v0[index]
        if v0 is not None:
            labels.append("v0")
            values.append(f"{v0:.2f} m/s")
        return "\n".join(labels), "\n".join(values)

    # ---- end -------------------------------------------------------------------------------

    def finish(self) -> list[Path]:
        """Render the last sample (if it fell between frames), close the videos, write the poster
        and the keyframes. Returns the files written (also kept in ``written``)."""
        try:
            if self.renderer is None or not self.qpos:
                raise RenderError("video: the run produced no samples to render")
            start = time.perf_counter()
            last = len(self.qpos) - 1
            if self._rendered_index != last:
                self.renderer.set_qpos(self.qpos[last])
                self._render(last, 1)
            for writer in self._writers:
                writer.close()
            self._writers = []
            mark = time.perf_counter()
            self.timings["flush_s"] += mark - start
            assert self._last_frame is not None
            poster = _write_png(self.out_dir / "poster.png", np.flipud(self._last_frame))
            keyframes = _write_png(self.out_dir / "keyframes.png", self._keyframes())
            self.timings["stills_s"] += time.perf_counter() - mark
            self.written = [*self.paths, poster, keyframes]
            return self.written
        finally:
            self.close()

    def _keyframes(self) -> np.ndarray:
        """The overview camera: the final pose, translucent earlier snapshots, the whole trail."""
        from .plots import SNAPSHOTS, snapshot_indices

        renderer = self.renderer
        assert renderer is not None
        picks = snapshot_indices(np.array(self.ee)[:, :2], SNAPSHOTS)
        last = len(self.qpos) - 1
        renderer.set_qpos(self.qpos[last])
        renderer.update_scene(renderer.camera_id(KEYFRAME_CAMERA))
        for i in picks:
            if i != last:
                renderer.set_qpos(self.qpos[i])
                renderer.add_ghost(GHOST_ALPHA)
        renderer.set_qpos(self.qpos[last])
        self._add_overlays(last)
        digits = 0 if self.times[last] >= 20 else 1
        times = ", ".join(f"{self.times[i]:.{digits}f}" for i in picks)
        return np.flipud(renderer.draw(("snapshots at t [s]", times)))

    def close(self) -> None:
        """Release ffmpeg and GL (also after an error)."""
        for writer in self._writers:
            writer.abort()  # finish() closed the complete ones: what is left here is partial
        self._writers = []
        if self.renderer is not None:
            self.renderer.close()
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def describe(self, gl_backend: str | None = None) -> dict[str, Any]:
        """What was rendered, for ``summary.json`` (``video``)."""
        o = self.options
        return {
            "files": [p.name for p in self.paths], "cameras": list(o.cameras),
            "size": list(o.size), "fps": o.fps, "speed": o.speed, "frames": self.frames,
            "trail": o.trail, "discs": o.discs, "gl": gl_backend,
            "render_wall_s": sum(self.timings.values()), **self.timings,
        }  # fmt: skip


# ---------------------------------------------------------------------------------------------
# entry points
# ---------------------------------------------------------------------------------------------


def _v0_reader(model: Any) -> Callable[[Any], float | None]:
    """v0 as the backend records it: the rear-axle velocimeter's forward component."""
    import mujoco

    sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, V0_SENSOR)
    if sensor < 0:
        return lambda data: None
    address = int(model.sensor_adr[sensor])
    return lambda data: float(data.sensordata[address])


def simulate_with_video(
    scenario: Scenario,
    out_dir: str | Path,
    *,
    platform: str | None = None,
    progress: Callable[[float], None] | None = None,
    camera: str | Sequence[str] = (names.OVERVIEW,),
    size: str | Sequence[int] = DEFAULT_SIZE,
    fps: int = DEFAULT_FPS,
    speed: float | None = None,
    trail: bool = True,
    discs: bool = False,
    gl: str | None = None,
) -> Run:
    """Run the MuJoCo backend and render ``video.mp4``, ``poster.png``, ``keyframes.png`` into
    ``out_dir`` as it goes. The trajectory is the one :func:`mujoco_backend.simulate` gives without
    video, bit for bit: frames are drawn from a private copy of the model and data.

    Args:
        camera: one or more of :data:`CAMERAS` (one video file each); size: (w, h) or "WxH";
            fps: frames per second; speed: simulated seconds per video second (None:
            :data:`DEFAULT_SPEED`); trail: draw the end-effector trail; discs: show the protective
            discs; gl: ``egl`` or ``osmesa`` (None: ``MUJOCO_GL``, else EGL).

    Returns:
        The Run, with ``extra_summary["video"]`` describing what was rendered.

    Raises:
        RenderError: a bad option (named), no GL context, or ffmpeg failing.
    """
    from .mujoco_backend import simulate

    options = video_options(camera=camera, size=size, fps=fps, speed=speed, trail=trail,
                            discs=discs, gl=gl)  # fmt: skip
    check_frame_count(options, scenario.sim.t_max)
    recorder = VideoRecorder(scenario, out_dir, options)
    read_v0: list[Callable[[Any], float | None]] = []

    def on_sample(i: int, t: float, model: Any, data: Any) -> None:
        if recorder.renderer is None:
            recorder.open(model)
            read_v0.append(_v0_reader(model))
        recorder.sample(t, data.qpos, read_v0[0](data))

    try:
        run = simulate(scenario, platform, progress=progress, on_sample=on_sample)
        recorder.finish()
    finally:
        recorder.close()
    run.extra_summary["video"] = recorder.describe(_backend_name(recorder))
    return run


def _backend_name(recorder: VideoRecorder) -> str | None:
    return None if recorder.renderer is None else recorder.renderer.gl_backend


def _run_model(run_dir: Path, run: Run) -> Any:
    """The model that ran: the run directory's ``model.xml``, else rebuilt from its scenario."""
    import mujoco

    xml = run_dir / "model.xml"
    if xml.is_file():
        return mujoco.MjModel.from_xml_path(str(xml))
    from .mjcf import compile_model

    platform = run.extra_summary.get("platform", run.scenario.mujoco.platform)
    return compile_model(run.scenario, platform)


def count_frames(times: Sequence[float], frame_dt: float) -> int:
    """Frames a video of samples at ``times`` [s] gets: the schedule of :func:`frames_due` plus
    the final sample when it fell between frames."""
    frames, last = 0, -1
    for i, t in enumerate(times):
        due = frames_due(t, frames, frame_dt)
        if due:
            frames, last = frames + due, i
    return frames + (len(times) > 0 and last != len(times) - 1)


def render_run_dir(
    run_dir: str | Path,
    *,
    camera: str | Sequence[str] = (names.OVERVIEW,),
    size: str | Sequence[int] = DEFAULT_SIZE,
    fps: int = DEFAULT_FPS,
    speed: float | None = None,
    trail: bool = True,
    discs: bool = False,
    progress: bool = True,
    gl: str | None = None,
    out_dir: str | Path | None = None,
) -> list[Path]:
    """Render a finished MuJoCo run directory from its recorded ``qpos`` (no simulation).

    Same options as :func:`simulate_with_video`, and the same frames for the same options.
    ``progress`` shows a frame bar on a terminal (never in CI); ``out_dir`` defaults to the run
    directory. Returns the files written (videos, ``poster.png``, ``keyframes.png``).

    Raises:
        RenderError: a bad option, not a MuJoCo run directory, no GL context, ffmpeg failing.
    """
    options = video_options(camera=camera, size=size, fps=fps, speed=speed, trail=trail,
                            discs=discs, gl=gl)  # fmt: skip
    run_dir = Path(run_dir)
    missing = [f for f in ("scenario.yaml", "summary.json", "trajectory.npz")
               if not (run_dir / f).is_file()]  # fmt: skip
    if missing:
        raise RenderError(f"run_dir: {run_dir} is not a run directory (no {', '.join(missing)})")
    run = load_run(run_dir)
    if "qpos" not in run.extra_arrays:
        raise RenderError(
            f"run_dir: {run_dir} has no recorded qpos ({run.backend} run); render needs a MuJoCo run"
        )
    recorder = render_run(run, _run_model(run_dir, run), out_dir or run_dir, options,
                          progress=progress)  # fmt: skip
    return recorder.written


def render_run(
    run: Run, model: Any, out_dir: str | Path, options: VideoOptions, *, progress: bool = False
) -> VideoRecorder:
    """Render an in-memory MuJoCo Run (``extra_arrays["qpos"]``) of ``model`` into ``out_dir``.

    The work of :func:`render_run_dir`; returns the finished recorder (``written``, ``timings``).
    """
    qpos = run.extra_arrays["qpos"]
    if qpos.shape[1:] != (model.nq,):
        raise RenderError(f"run_dir: qpos has {qpos.shape[1]} columns, the model nq = {model.nq}")
    v0 = run.state[:, run.scenario.n + 3]
    check_frame_count(options, run.t_final)
    total = count_frames(run.t, options.frame_dt)
    recorder = VideoRecorder(run.scenario, out_dir, options, total_frames=total, progress=progress)
    try:
        recorder.open(model)
        for t, q, v in zip(run.t, qpos, v0, strict=True):
            recorder.sample(t, q, v)
        recorder.finish()
        return recorder
    finally:
        recorder.close()
