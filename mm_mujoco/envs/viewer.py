"""``mm-mujoco view``: MuJoCo's interactive viewer with the controller running in real time.

The scene is MuJoCo's passive viewer (``mujoco.viewer.launch_passive``) over the MuJoCo closed loop,
stepped by :class:`mm_mujoco.envs.env.MobileManipulatorEnv` with :class:`mm_mujoco.envs.policies.LbcsPolicy`.
Keys, as in MuJoCo's own viewer: Space pauses and resumes, Backspace starts the run again, ``=`` / ``-``
double / halve the speed (simulated seconds per wall second), Tab / Shift+Tab show the side panels.
The target disc, the protective discs and, when the scenario has ``guidance.waypoints``, the route are
drawn in the scene. Moving obstacles move with the simulated time (the loop's mocap bodies, copied
into the viewer's data every frame), each drawing its track so far as a faint line on the floor.
"""

from __future__ import annotations

import logging
import os
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from mm_mujoco.errors import MmError
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim import names

log = logging.getLogger(__name__)

FRAME_S = 1.0 / 60.0  # wall time between viewer syncs
SETTLE_S = 15.0  # re-aim the camera this long after opening (the viewer's loading resets it)
MAX_STEP_WALL_S = 0.1  # at most this much wall time stepping per frame (no spiral when behind)
CLOSE_WAIT_S = 60.0  # wait this long for the viewer's window thread to destroy the window
ROUTE_RGBA = np.array([0.1, 0.45, 0.95, 0.9], dtype=np.float32)
ROUTE_WIDTH = 0.06  # [m]
KEY_SPACE, KEY_BACKSPACE, KEY_EQUAL, KEY_MINUS = 32, 259, 61, 45  # GLFW key codes
TRACK_RGBA = np.array([0.55, 0.2, 0.75, 0.6], dtype=np.float32)  # the videos' track colour
TRACK_SPACING_S = 0.5  # [s] simulated between the points of a moving obstacle's track
TRACK_CAP = 400  # points per track; beyond it the track is thinned by half (spacing doubled)
TRACK_WIDTH = 2.0  # [px]


class NoDisplayError(MmError):
    """There is no display to open the viewer's window on."""


class ViewResult(NamedTuple):
    """How a viewing session ended: the run's outcome (None while still going), the clocks, and
    what closed the window: ``"duration"`` (``--duration`` elapsed) or ``"window"`` (its close
    button, the window manager, or any other request to close it)."""

    outcome: str | None
    message: str
    sim_time: float  # [s] simulated
    wall_time: float  # [s]
    frames: int
    closed_by: str = "window"


@dataclass
class _Keys:
    """Viewer key state, written by the viewer thread's key callback."""

    speed: float
    paused: bool = False
    reset: bool = False

    def on_key(self, key: int) -> None:
        if key == KEY_SPACE:
            self.paused = not self.paused
        elif key == KEY_BACKSPACE:
            self.reset = True
        elif key == KEY_EQUAL:
            self.speed *= 2.0
        elif key == KEY_MINUS:
            self.speed /= 2.0


def check_display() -> None:
    """Raise :class:`NoDisplayError` (one line) unless a window can be opened."""
    display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    if sys.platform.startswith("linux") and not display:
        raise NoDisplayError("no display: DISPLAY is not set (run on a desktop, or under xvfb-run)")
    import glfw

    with warnings.catch_warnings():  # GLFW's own multi-line warning: the one line below says it
        warnings.simplefilter("ignore", glfw.GLFWError)
        opened = glfw.init()  # an unreachable DISPLAY: fail here, not in the viewer's thread
    if not opened:
        raise NoDisplayError(f"no display: cannot open {display or 'the display'}")
    glfw.terminate()


def route_points(scenario: Scenario) -> np.ndarray:
    """The planned route (K, 2) when the scenario has ``guidance.waypoints``, else (0, 2)."""
    guidance = getattr(scenario, "guidance", None)
    points = np.asarray(getattr(guidance, "waypoints", ()), dtype=float)
    return points.reshape(-1, 2) if points.size else np.zeros((0, 2))


class Tracks:
    """Each moving obstacle's track (its reference point) from t = 0 to the simulated time now:
    points every :data:`TRACK_SPACING_S`, and the point now."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.reset()

    def reset(self) -> None:
        self.spacing = TRACK_SPACING_S
        self._points: list[np.ndarray] = []  # (M, 2) at k·spacing, k = 0, 1, ..

    def update(self, t: float) -> np.ndarray:
        """(K, M, 2) the tracks up to ``t`` [s] (the last point: where the obstacles are at t)."""
        from mm_mujoco.report.moving import reference_points

        while len(self._points) * self.spacing <= t:
            self._points.append(reference_points(self.scenario, len(self._points) * self.spacing))
            if len(self._points) > TRACK_CAP:
                self._points, self.spacing = self._points[::2], 2.0 * self.spacing
        return np.array([*self._points, reference_points(self.scenario, t)])


def _draw_tracks(scene: Any, tracks: np.ndarray, height: float) -> None:
    """Line segments along each track (columns of ``tracks``) appended to the user scene."""
    import mujoco

    line = mujoco.mjtGeom.mjGEOM_LINE
    for j in range(tracks.shape[1]):
        for a, b in zip(tracks[:-1, j], tracks[1:, j], strict=True):
            if scene.ngeom >= scene.maxgeom:
                return
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, line, np.zeros(3), np.zeros(3), np.eye(3).ravel(), TRACK_RGBA)
            mujoco.mjv_connector(geom, line, TRACK_WIDTH, np.array([*a, height]), np.array([*b, height]))
            scene.ngeom += 1


def _draw_route(scene: Any, points: np.ndarray, start: np.ndarray, height: float) -> None:
    """Capsules from the start through every waypoint into the user scene (replacing its geoms)."""
    import mujoco

    scene.ngeom = 0
    path = np.vstack([start[None, :2], points]) if len(points) else np.zeros((0, 2))
    for a, b in zip(path[:-1], path[1:], strict=True):
        if scene.ngeom >= scene.maxgeom:
            break
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), ROUTE_RGBA
        )
        mujoco.mjv_connector(
            geom, mujoco.mjtGeom.mjGEOM_CAPSULE, ROUTE_WIDTH, np.array([*a, height]), np.array([*b, height])
        )
        scene.ngeom += 1


def _show_scene(viewer: Any, model: Any, scenario: Scenario) -> None:
    """Overview camera, protective discs visible, route drawn."""
    import mujoco

    with viewer.lock():
        viewer.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        viewer.cam.fixedcamid = model.camera(names.OVERVIEW).id
        viewer.opt.geomgroup[model.geom(names.disc(0)).group] = 1
        _draw_route(viewer.user_scn, route_points(scenario), scenario.initial_state, 0.05)


def _show_tracks(viewer: Any, scenario: Scenario, tracks: np.ndarray) -> None:
    """The route, then the moving obstacles' tracks so far, in the user scene (under its lock)."""
    _draw_route(viewer.user_scn, route_points(scenario), scenario.initial_state, 0.05)
    _draw_tracks(viewer.user_scn, tracks, 0.03)


def view(
    scenario: Scenario, platform: str | None = None, *, duration: float | None = None, speed: float = 1.0
) -> ViewResult:
    """Open the viewer and run the controller in real time until the window closes or ``duration``
    seconds of wall time have passed; raises :class:`NoDisplayError` without a display."""
    import mujoco
    import mujoco.viewer

    from mm_mujoco.envs.env import MobileManipulatorEnv
    from mm_mujoco.envs.policies import LbcsPolicy
    from mm_mujoco.sim.backend import load_physics

    check_display()
    platform = platform or scenario.mujoco.platform
    env = MobileManipulatorEnv(scenario, backend="mujoco", platform=platform)
    policy = LbcsPolicy(scenario)
    model, data = load_physics(scenario, platform)  # the viewer's copy; the loop's is copied in
    keys = _Keys(speed=speed)
    tracks = Tracks(scenario) if scenario.moving else None
    step = env.reset()
    policy(step.observation)  # compiles (or loads) the kernels before the clock starts
    frames, closed_by = 0, "window"
    before = set(threading.enumerate())
    # the scene fills the window; Tab / Shift+Tab show MuJoCo's side panels, as in its own viewer
    viewer = mujoco.viewer.launch_passive(
        model, data, key_callback=keys.on_key, show_left_ui=False, show_right_ui=False
    )
    window_threads = [t for t in threading.enumerate() if t not in before]
    try:
        opened = last = time.monotonic()
        sim_goal = 0.0
        while viewer.is_running():
            now = time.monotonic()
            if duration is not None and now - opened >= duration:
                closed_by = "duration"
                break
            # the viewer's render thread resets the camera when it finishes loading, some time after
            # launch_passive returns: aim again whenever that happened within the first seconds
            reset = viewer.cam.type != mujoco.mjtCamera.mjCAMERA_FIXED
            if frames == 0 or (now - opened < SETTLE_S and reset):
                _show_scene(viewer, model, scenario)
            if keys.reset:
                step, sim_goal, keys.reset = env.reset(), 0.0, False
                if tracks is not None:
                    tracks.reset()
            if not keys.paused and not step.last():
                sim_goal += (now - last) * keys.speed
                while env.t < sim_goal and not step.last() and time.monotonic() - now < MAX_STEP_WALL_S:
                    step = env.step(policy(step.observation))
                if step.last():
                    log.info("view: %s — %s", env.outcome, env.message)
            last = now
            physics = env.physics
            with viewer.lock():
                mujoco.mj_copyData(data, model, physics.data.ptr)  # the moving obstacles' mocap poses too
                if tracks is not None:
                    _show_tracks(viewer, scenario, tracks.update(env.t))
            viewer.sync()
            frames += 1
            time.sleep(max(0.0, FRAME_S - (time.monotonic() - now)))
    finally:
        viewer.close()
        _wait_closed(window_threads)
    outcome = None if env.outcome is None else str(env.outcome)
    return ViewResult(outcome, env.message, env.t, time.monotonic() - opened, frames, closed_by)


def _wait_closed(threads: list[threading.Thread]) -> None:
    """Wait until the viewer's window threads have destroyed the window and ended.

    ``Handle.close`` only asks the render thread to stop. Returning before it has destroyed the
    window frees the model and data it still draws, and the interpreter's exit then terminates
    GLFW under it: a segmentation fault or an X error (GLXBadDrawable in X_GLXSwapBuffers) that
    aborts or hangs the process.
    """
    deadline = time.monotonic() + CLOSE_WAIT_S
    for thread in threads:
        thread.join(max(0.0, deadline - time.monotonic()))
    if any(thread.is_alive() for thread in threads):
        log.warning("view: the viewer's window did not close within %.0f s", CLOSE_WAIT_S)
