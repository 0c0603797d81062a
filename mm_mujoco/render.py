"""Offscreen rendering of MuJoCo runs to H.264 mp4, headless (EGL or OSMesa).

Two entry points give the same frames: :func:`simulate_with_video` renders while the MuJoCo backend
simulates (from its ``on_sample`` hook), :func:`render_run_dir` renders a finished run directory from
its recorded ``qpos``. Either way each frame is drawn from a private ``MjData`` whose ``qpos`` is set
from the sample and whose kinematics are recomputed, so rendering never touches the simulation's data.

Frame k shows the first sample at or after simulated time k·speed/fps (duplicated when samples are
sparser than frames), plus one last frame at the final sample. Overlays are geoms added to the
``mjvScene`` (target disc, end-effector trail, protective discs of eqs (3)–(4) and Sec. III-B) and a
text overlay drawn by ``mjr_overlay`` into the same framebuffer before read-back: nothing is painted
over pixels. Pixels go bottom-up straight to ffmpeg (``-vf vflip``) through a writer thread, so
encoding overlaps rendering.

Outputs in the run directory: ``video.mp4`` (first camera; ``video-<camera>.mp4`` for each further
camera), ``poster.png`` (the first camera's last frame) and ``keyframes.png`` (the whole path with
robot snapshots from the ``overview`` camera, like the paper's Fig. 2).
"""

from __future__ import annotations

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

from .errors import RenderError
from .kinematics import body_centres
from .results import Run, load_run
from .scenario import Scenario

CAMERAS = ("overview", "track", "chase")
GL_BACKENDS = ("egl", "osmesa")
DEFAULT_SIZE = (1280, 720)
DEFAULT_FPS = 30
# [sim s per video s]: the bundled paper run arrives at t ≈ 80–130 s, a 20–33 s video
DEFAULT_SPEED = 4.0
MAX_SIZE = 4096  # [px] per side; far beyond any video player's needs, within llvmpipe's limits
KEYFRAME_SNAPSHOTS = 6
GHOST_ALPHA = 0.35  # opacity of the earlier robot snapshots in keyframes.png
X264 = ["-preset", "veryfast", "-crf", "20", "-movflags", "+faststart"]
_TRAIL_CAP = 4000  # at most this many trail segments (user geoms) per frame
_QUEUE_FRAMES = 8  # frames buffered between the renderer and each encoder

_TARGET_RGBA = np.array([0.2, 0.85, 0.25, 0.55], np.float32)
_TRAIL_RGBA = np.array([0.1, 0.35, 1.0, 1.0], np.float32)
_DISC_RGBA = np.array([1.0, 0.55, 0.0, 0.25], np.float32)


# ---------------------------------------------------------------------------------------------
# options
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class VideoOptions:
    """Validated render options; ``speed`` is simulated seconds per video second."""

    cameras: tuple[str, ...] = ("overview",)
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
            raise RenderError(
                f"--size: {w}x{h} needs even sides from 16 to {MAX_SIZE} px (H.264 yuv420p)"
            )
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
    camera: str | Iterable[str] = ("overview",),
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
        raise RenderError(
            f"MUJOCO_GL: {chosen!r} cannot render headless; choose MUJOCO_GL=egl|osmesa"
        )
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

    scales = [(360, mujoco.mjtFontScale.mjFONTSCALE_100), (800, mujoco.mjtFontScale.mjFONTSCALE_150),
              (1200, mujoco.mjtFontScale.mjFONTSCALE_200)]  # fmt: skip
    for limit, scale in scales:
        if height <= limit:
            return int(scale)
    return int(mujoco.mjtFontScale.mjFONTSCALE_250)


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

    def add_polyline(self, points: np.ndarray, radius: float, rgba: np.ndarray) -> None:
        """Capsules joining consecutive (x, y, z) points."""
        mj = self._mj
        for a, b in zip(points[:-1], points[1:], strict=True):
            geom = self._next_geom()
            mj.mjv_initGeom(geom, mj.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                            np.eye(3).ravel(), rgba)  # fmt: skip
            mj.mjv_connector(geom, mj.mjtGeom.mjGEOM_CAPSULE, radius, a, b)

    def draw(self, overlay: tuple[str, str] | None = None, out: np.ndarray | None = None) -> np.ndarray:
        """Render the scene (and the text overlay) and read the pixels back, bottom row first."""
        mj = self._mj
        self._gl.make_current()
        mj.mjr_render(self._rect, self.scene, self._context)
        if overlay is not None:
            mj.mjr_overlay(mj.mjtFont.mjFONT_NORMAL, mj.mjtGridPos.mjGRID_TOPLEFT, self._rect,
                           overlay[0], overlay[1], self._context)  # fmt: skip
        pixels = np.empty((self.height, self.width, 3), np.uint8) if out is None else out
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
        segid = pixels[..., 0] + 256 * pixels[..., 1] + 65536 * pixels[..., 2] - 1
        ids = np.full(self.scene.ngeom + 1, -1, np.int64)
        for j in range(self.scene.ngeom):
            geom = self.scene.geoms[j]
            if geom.segid >= 0 and geom.objtype == mj.mjtObj.mjOBJ_GEOM:
                ids[geom.segid] = geom.objid
        return np.flipud(ids[segid.clip(-1, self.scene.ngeom)])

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
        self._writer = imageio_ffmpeg.write_frames(
            str(path), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=None,
            macro_block_size=2, ffmpeg_log_level="error", output_params=["-vf", "vflip", *X264],
        )  # fmt: skip
        self._writer.send(None)  # starts ffmpeg
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue(maxsize=_QUEUE_FRAMES)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, name=f"mp4:{path.name}", daemon=True)
        self._thread.start()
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
        self._queue.put(None)
        self._thread.join()
        try:
            self._writer.close()
        except Exception as exc:  # noqa: BLE001
            self._error = self._error or exc
        if self._error is not None:
            raise RenderError(f"video: ffmpeg failed writing {self.path.name}: {self._error}")


def _write_png(path: Path, image: np.ndarray) -> Path:
    import imageio.v3 as iio

    tmp = path.with_name(path.name + ".tmp.png")
    iio.imwrite(tmp, image)
    os.replace(tmp, path)
    return path


# ---------------------------------------------------------------------------------------------
# the recorder shared by both entry points
# ---------------------------------------------------------------------------------------------


class VideoRecorder:
    """Turns a sequence of samples (i, t, qpos, state) into the videos, poster and keyframes.

    Fed identically during a run and from a run directory, which is what makes the frames equal.
    ``state`` is the paper's x (for v0 in the text and the protective discs); may be None.
    """

    def __init__(
        self, scenario: Scenario, out_dir: Path, options: VideoOptions, *,
        total_frames: int | None = None, progress: bool = False,
    ) -> None:  # fmt: skip
        self.scenario = scenario
        self.out_dir = Path(out_dir)
        self.options = options
        self.paths = video_paths(self.out_dir, options.cameras)
        self._renderer: FrameRenderer | None = None
        self._writers: list[Mp4Writer] = []
        self._cams: list[int] = []
        self._ee_site = -1
        self.qpos: list[np.ndarray] = []
        self.states: list[np.ndarray | None] = []
        self.times: list[float] = []
        self.ee: list[np.ndarray] = []  # end-effector (x, y, z) per sample [m]
        self._trail: list[np.ndarray] = []
        self._trail_step = 0.002 * float(np.max(scenario.workspace))  # [m] between trail points
        self._rendered_index = -1
        self._last_frames: list[np.ndarray] = []
        self.frames = 0
        self._bar = None
        if progress and progress_enabled():
            from tqdm import tqdm

            self._bar = tqdm(total=total_frames, unit="frame", desc="render", leave=False)

    # ---- setup -----------------------------------------------------------------------------

    def open(self, model: Any) -> None:
        import mujoco

        w, h = self.options.size
        trail = _TRAIL_CAP if self.options.trail else 0
        self._renderer = FrameRenderer(model, (w, h), gl=self.options.gl,
                                       extra_geoms=trail + self.scenario.n + 4)  # fmt: skip
        self._cams = [self._renderer.camera_id(name) for name in self.options.cameras]
        self._renderer.camera_id("overview")  # keyframes.png needs it
        self._ee_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee")
        if self._ee_site < 0:
            raise RenderError("model: no site 'ee' (the end-effector) to draw the trail from")
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self._writers = [Mp4Writer(p, (w, h), self.options.fps) for p in self.paths]

    # ---- per sample --------------------------------------------------------------------------

    def sample(self, i: int, t: float, qpos: np.ndarray, state: np.ndarray | None) -> None:
        """Record sample i and render every frame that is due at its time ``t`` [s]."""
        renderer = self._renderer
        assert renderer is not None, "open() first"
        qpos = np.array(qpos, dtype=float)
        renderer.set_qpos(qpos)
        ee = renderer.data.site_xpos[self._ee_site].copy()
        self.qpos.append(qpos)
        self.states.append(None if state is None else np.array(state, dtype=float))
        self.times.append(float(t))
        self.ee.append(ee)
        self._extend_trail(ee)
        due = frames_due(t, self.frames, self.options.frame_dt)
        if due:
            self._render(len(self.qpos) - 1, due)

    def _extend_trail(self, ee: np.ndarray) -> None:
        if not self._trail or np.hypot(*(ee[:2] - self._trail[-1][:2])) >= self._trail_step:
            self._trail.append(ee)
            if len(self._trail) > _TRAIL_CAP:
                self._trail = self._trail[::2]  # thin deterministically, keep the span

    def _render(self, index: int, repeat: int) -> None:
        renderer = self._renderer
        assert renderer is not None
        self._last_frames = []
        for cam, writer in zip(self._cams, self._writers, strict=True):
            renderer.update_scene(cam)
            self._add_overlays(index)
            frame = renderer.draw(self._text(index))
            writer.write(frame, repeat)
            self._last_frames.append(frame)
        self._rendered_index = index
        self.frames += repeat
        if self._bar is not None:
            self._bar.update(repeat)

    def _add_overlays(self, index: int, trail: Sequence[np.ndarray] | None = None) -> None:
        renderer = self._renderer
        assert renderer is not None
        sc = self.scenario
        renderer.add_disc(sc.target_center, sc.target_radius, 0.01, _TARGET_RGBA)
        points = self._trail if trail is None else trail
        if self.options.trail:
            path = [*points, self.ee[index]] if points else [self.ee[index]]
            if len(path) > 1:
                renderer.add_polyline(np.array(path), self._trail_radius(), _TRAIL_RGBA)
        state = self.states[index]
        if self.options.discs and state is not None:
            centres = body_centres(np.ascontiguousarray(state[: sc.n + 3]), sc.lengths)
            z = float(sc.mujoco.height)
            for centre, radius in zip(centres, sc.radii, strict=True):
                renderer.add_disc(centre, float(radius), z, _DISC_RGBA)

    def _trail_radius(self) -> float:
        return 0.004 * float(np.max(self.scenario.workspace)) / 2

    def _text(self, index: int) -> tuple[str, str]:
        """The text overlay: t, distance of the end-effector to the target centre, v0."""
        distance = float(np.hypot(*(self.ee[index][:2] - self.scenario.target_center)))
        labels, values = ["t", "distance to target"], [f"{self.times[index]:7.2f} s",
                                                        f"{distance:7.2f} m"]  # fmt: skip
        state = self.states[index]
        if state is not None:
            labels.append("v0")
            values.append(f"{state[self.scenario.n + 3]:7.2f} m/s")
        return "\n".join(labels), "\n".join(values)

    # ---- end -------------------------------------------------------------------------------

    def finish(self) -> list[Path]:
        """The final frame (if the last sample fell between frames), the poster and keyframes."""
        try:
            if self._renderer is None:
                raise RenderError("video: the run produced no samples to render")
            last = len(self.qpos) - 1
            if self._rendered_index != last:
                self._renderer.set_qpos(self.qpos[last])
                self._render(last, 1)
            for writer in self._writers:
                writer.close()
            self._writers = []
            paths = list(self.paths)
            paths.append(_write_png(self.out_dir / "poster.png", np.flipud(self._last_frames[0])))
            paths.append(_write_png(self.out_dir / "keyframes.png", self._keyframes()))
            return paths
        finally:
            self.close()

    def _keyframes(self) -> np.ndarray:
        """The overview camera: the final pose, translucent earlier snapshots, the whole trail."""
        from .plots import snapshot_indices

        renderer = self._renderer
        assert renderer is not None
        picks = snapshot_indices(np.array(self.ee)[:, :2], KEYFRAME_SNAPSHOTS)
        last = len(self.qpos) - 1
        renderer.set_qpos(self.qpos[last])
        renderer.update_scene(renderer.camera_id("overview"))
        for i in picks:
            if i != last:
                renderer.set_qpos(self.qpos[i])
                renderer.add_ghost(GHOST_ALPHA)
        self._add_overlays(last)
        times = ", ".join(f"{self.times[i]:.0f}" for i in picks)
        return np.flipud(renderer.draw(("snapshots at t [s]", times)))

    def close(self) -> None:
        """Release GL and ffmpeg (also on error)."""
        for writer in self._writers:
            try:
                writer.close()
            except RenderError:
                pass
        self._writers = []
        if self._renderer is not None:
            self._renderer.close()
        if self._bar is not None:
            self._bar.close()
            self._bar = None
