"""``mm-mujoco view`` as a person meets it: without a display one line and exit 2; under a virtual X
display (Xvfb) a real window whose screenshot shows the scene, robot and obstacles, and that closes
cleanly (exit 0, a last line saying so) at ``--duration`` and by its close button."""

import ctypes
import ctypes.util
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.envs.viewer import route_points
from mm_mujoco.sim.mjcf import _COLORS as COLOURS

SCREEN = "1280x720x24"


def test_without_a_display_it_says_so_in_one_line_and_exits_2():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run(
        [sys.executable, "-m", "mm_mujoco", "view", "--duration", "1"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "no display" in result.stderr


def test_an_unreachable_display_is_one_line_and_exit_2():
    result = subprocess.run(
        [sys.executable, "-m", "mm_mujoco", "view", "--duration", "1"],
        capture_output=True,
        text=True,
        env={**os.environ, "DISPLAY": ":987"},
        timeout=120,
    )
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "cannot open :987" in result.stderr


def test_keys_pause_reset_and_change_speed_as_in_mujocos_viewer():
    from mm_mujoco.envs.viewer import KEY_BACKSPACE, KEY_EQUAL, KEY_MINUS, KEY_SPACE, _Keys

    keys = _Keys(speed=1.0)
    keys.on_key(KEY_SPACE)
    keys.on_key(KEY_EQUAL)
    keys.on_key(KEY_EQUAL)
    keys.on_key(KEY_MINUS)
    keys.on_key(KEY_BACKSPACE)
    assert keys.paused and keys.reset and keys.speed == 2.0
    keys.on_key(KEY_SPACE)
    assert not keys.paused


def test_bad_duration_is_named():
    result = subprocess.run(
        [sys.executable, "-m", "mm_mujoco", "view", "--duration", "-1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "--duration: must be > 0" in result.stderr


def test_route_points_are_empty_without_guidance():
    assert route_points(mm.load_scenario()).shape == (0, 2)


def _start_xvfb():
    """A private X server on a free display number (``-displayfd`` tells which)."""
    read, write = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", SCREEN, "-nolisten", "tcp"],
        pass_fds=(write,),
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as pipe:
        number = pipe.readline().strip()
    return server, f":{number}"


def _needs_xvfb():
    if not shutil.which("Xvfb"):
        pytest.skip("needs Xvfb (bash tools/setup-gl.sh installs it)")


def _view(display, *args):
    env = {**os.environ, "DISPLAY": display}
    command = [sys.executable, "-m", "mm_mujoco", "view", *args]
    return subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _last_line(text):
    lines = text.strip().splitlines()
    return lines[-1] if lines else ""


_ulong, _ptr = ctypes.c_ulong, ctypes.c_void_p


class _ClientMessage(ctypes.Structure):  # Xlib's XClientMessageEvent
    _fields_ = [
        ("type", ctypes.c_int),
        ("serial", _ulong),
        ("send_event", ctypes.c_int),
        ("display", _ptr),
        ("window", _ulong),
        ("message_type", _ulong),
        ("format", ctypes.c_int),
        ("data", ctypes.c_long * 5),
    ]


class _Event(ctypes.Union):  # Xlib's XEvent: 24 longs
    _fields_ = [("xclient", _ClientMessage), ("pad", ctypes.c_long * 24)]


class _X11:
    """Just enough of Xlib (ctypes) to find the viewer's window and ask it to close as a window
    manager's close button does: a WM_PROTOCOLS client message carrying WM_DELETE_WINDOW."""

    CLIENT_MESSAGE = 33
    SIGNATURES = {
        "XOpenDisplay": (_ptr, [ctypes.c_char_p]),
        "XDefaultRootWindow": (_ulong, [_ptr]),
        "XQueryTree": (
            ctypes.c_int,
            [
                _ptr,
                _ulong,
                ctypes.POINTER(_ulong),
                ctypes.POINTER(_ulong),
                ctypes.POINTER(_ptr),
                ctypes.POINTER(ctypes.c_uint),
            ],
        ),
        "XFetchName": (ctypes.c_int, [_ptr, _ulong, ctypes.POINTER(_ptr)]),
        "XInternAtom": (_ulong, [_ptr, ctypes.c_char_p, ctypes.c_int]),
        "XSendEvent": (ctypes.c_int, [_ptr, _ulong, ctypes.c_int, ctypes.c_long, _ptr]),
        "XFlush": (ctypes.c_int, [_ptr]),
        "XFree": (ctypes.c_int, [_ptr]),
        "XCloseDisplay": (ctypes.c_int, [_ptr]),
    }

    def __init__(self, display):
        self.x = ctypes.CDLL(ctypes.util.find_library("X11"))
        for name, (res, args) in self.SIGNATURES.items():
            getattr(self.x, name).restype, getattr(self.x, name).argtypes = res, args
        self.dpy = self.x.XOpenDisplay(display.encode())
        assert self.dpy, f"cannot open {display}"

    def windows(self, prefix):
        """Top-level windows whose name starts with ``prefix``."""
        root, parent, children, count = _ulong(), _ulong(), _ptr(), ctypes.c_uint()
        self.x.XQueryTree(self.dpy, self.x.XDefaultRootWindow(self.dpy), root, parent, children, count)
        ids = list(ctypes.cast(children, ctypes.POINTER(_ulong))[: count.value]) if count.value else []
        if children:
            self.x.XFree(children)
        found = []
        for window in ids:
            name = _ptr()
            if self.x.XFetchName(self.dpy, window, name) and name:
                if ctypes.string_at(name).decode(errors="replace").startswith(prefix):
                    found.append(window)
                self.x.XFree(name)
        return found

    def close(self, window):
        """What a window manager's close button sends."""
        event = _Event()
        atom = self.x.XInternAtom
        event.xclient = _ClientMessage(
            type=self.CLIENT_MESSAGE,
            window=window,
            format=32,
            message_type=atom(self.dpy, b"WM_PROTOCOLS", 0),
        )
        event.xclient.data[0] = atom(self.dpy, b"WM_DELETE_WINDOW", 0)
        self.x.XSendEvent(self.dpy, window, 0, 0, ctypes.byref(event))
        self.x.XFlush(self.dpy)

    def disconnect(self):
        self.x.XCloseDisplay(self.dpy)


def _like(rgb, colour, tol=0.05):
    """Pixels of the hue of a material colour (chromaticity within ``tol``), lit or shaded."""
    total = rgb.sum(axis=-1, keepdims=True)
    chroma = rgb / np.maximum(total, 1)
    ref = np.asarray(colour[:3]) / sum(colour[:3])
    return (np.abs(chroma - ref).max(axis=-1) < tol) & (total[..., 0] > 150)


def scene_pixels(image):
    """Fractions of the screen showing the checkered floor, the ellipses' red and the chassis' blue
    (seen through its translucent protective disc: b − r > 100 and b > 180, which neither the sky,
    the floor, the rods nor a disc over the floor reach)."""
    rgb = image[..., :3].astype(float)
    grey = (rgb.max(axis=-1) - rgb.min(axis=-1) < 20) & (rgb.mean(axis=-1) > 140)
    chassis = (rgb[..., 2] - rgb[..., 0] > 100) & (rgb[..., 2] > 180)
    return {"floor": grey.mean(), "obstacles": _like(rgb, COLOURS["ellipse"]).mean(), "robot": chassis.mean()}


@pytest.mark.slow
@pytest.mark.render
def test_the_viewer_window_shows_robot_and_obstacles(tmp_path):
    if not (shutil.which("Xvfb") and shutil.which("import")):
        pytest.skip("needs Xvfb and ImageMagick's import (bash tools/setup-gl.sh installs them)")
    server, display = _start_xvfb()
    shot = Path(os.environ.get("MM_VIEWER_SHOT", tmp_path / "viewer.png"))
    env = {**os.environ, "DISPLAY": display}
    viewer = subprocess.Popen(
        [sys.executable, "-m", "mm_mujoco", "view", "--duration", "60"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        seen = {"floor": 0.0, "obstacles": 0.0, "robot": 0.0}
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and viewer.poll() is None and min(seen.values()) == 0.0:
            time.sleep(2)  # until the window shows the scene, not black, "LOADING..." or a first view
            subprocess.run(
                ["import", "-display", display, "-window", "root", str(shot)], check=True, timeout=30
            )
            seen = scene_pixels(iio.imread(shot))
    finally:
        try:
            viewer.kill()
            _, err = viewer.communicate(timeout=30)
        finally:  # never leave the X server running
            server.kill()
            server.wait(timeout=30)
    # the window is 2/3 of the 1280x720 screen: the floor ~ 18 %, 20 ellipses ~ 1.3 %, the car ~ 0.02 %
    assert seen["floor"] > 0.05, f"no scene in the screenshot ({seen}); the viewer said: {err[-500:]}"
    assert seen["obstacles"] > 0.005, f"no obstacles in the screenshot ({seen})"
    assert seen["robot"] > 0.00005, f"no robot in the screenshot ({seen})"


def test_the_route_is_drawn_through_every_waypoint():
    import types

    import mujoco

    from mm_mujoco.envs.viewer import _draw_route
    from mm_mujoco.sim.backend import load_physics

    sc = mm.load_scenario()
    model, _ = load_physics(sc, "wheeled")
    scene = mujoco.MjvScene(model, maxgeom=50)
    waypoints = np.array([[10.0, 10.0], [20.0, 30.0], [49.0, 45.0]])
    fake = types.SimpleNamespace(guidance=types.SimpleNamespace(waypoints=waypoints))
    _draw_route(scene, route_points(fake), sc.initial_state, 0.05)
    assert scene.ngeom == 3  # start → w1 → w2 → w3
    np.testing.assert_allclose(scene.geoms[2].pos[:2], (waypoints[1] + waypoints[2]) / 2)


@pytest.mark.slow
@pytest.mark.render
def test_duration_closes_the_viewer_with_exit_0_and_says_so_every_time():
    """On main 4 of 9 such runs ended with a segmentation fault (exit 139), one hung after an X error,
    and the last line said "still running"."""
    _needs_xvfb()
    server, display = _start_xvfb()
    try:
        for _ in range(5):
            viewer = _view(display, "--duration", "3")
            out, err = viewer.communicate(timeout=300)
            assert viewer.returncode == 0, f"exit {viewer.returncode}: {err[-500:]}"
            assert _last_line(out).startswith("view: closed after --duration 3 s;"), out
    finally:
        server.kill()
        server.wait(timeout=30)


@pytest.mark.slow
@pytest.mark.render
def test_the_close_button_ends_the_viewer_with_exit_0_and_says_so():
    _needs_xvfb()
    server, display = _start_xvfb()
    x11 = _X11(display)
    viewer = _view(display, "--duration", "600")
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and viewer.poll() is None and not x11.windows("MuJoCo"):
            time.sleep(1)
        windows = x11.windows("MuJoCo")
        assert windows, "the viewer opened no window"
        time.sleep(3)  # let it draw and run a little
        x11.close(windows[0])
        out, err = viewer.communicate(timeout=120)
        assert viewer.returncode == 0, f"exit {viewer.returncode}: {err[-500:]}"
        assert _last_line(out).startswith("view: window closed;"), out
        assert not x11.windows("MuJoCo")
    finally:
        if viewer.poll() is None:
            viewer.kill()
            viewer.communicate(timeout=30)
        x11.disconnect()
        server.kill()
        server.wait(timeout=30)


MOVING = {
    "obstacles": {
        "ellipses": [
            {"center": [20, 30], "axes": [4, 3], "angle": 0, "motion": {"type": "linear", "velocity": [3, 0]}}
        ],
        "rods": [
            {
                "start": [30, 10],
                "end": [36, 10],
                "motion": {"type": "circle", "center": [33, 16], "omega": 0.3},
            }
        ],
    }
}


def test_moving_tracks_grow_with_the_time_and_are_drawn_as_lines():
    import mujoco

    from mm_mujoco.envs.viewer import TRACK_CAP, TRACK_SPACING_S, Tracks, _draw_tracks
    from mm_mujoco.report.moving import reference_points
    from mm_mujoco.sim.backend import load_physics

    sc = mm.load_scenario(MOVING)
    tracks = Tracks(sc)
    now = tracks.update(2.2)
    assert now.shape == (6, 2, 2)  # t = 0, 0.5, .., 2.0, and 2.2
    np.testing.assert_array_equal(now[3], reference_points(sc, 3 * TRACK_SPACING_S))
    np.testing.assert_array_equal(now[-1], reference_points(sc, 2.2))
    assert np.hypot(*(now[-1, 0] - now[0, 0])) == pytest.approx(3.0 * 2.2)  # the ellipse at 3 m/s
    long = tracks.update(TRACK_CAP * TRACK_SPACING_S + 1.0)
    assert len(long) <= TRACK_CAP + 1 and tracks.spacing == 2 * TRACK_SPACING_S
    tracks.reset()
    assert tracks.update(0.0).shape == (2, 2, 2)
    model, _ = load_physics(sc, "wheeled")
    scene = mujoco.MjvScene(model, maxgeom=50)
    _draw_tracks(scene, now, 0.03)
    assert scene.ngeom == 2 * 5  # five segments per obstacle
    assert {scene.geoms[k].type for k in range(scene.ngeom)} == {mujoco.mjtGeom.mjGEOM_LINE}
    np.testing.assert_allclose(scene.geoms[4].pos, [*now[4, 0], 0.03], rtol=1e-6)  # a line starts there


def _red_centre(image):
    """(column, row) of the pixels of the ellipses' colour, and how many there are."""
    if image.ndim == 2:  # ImageMagick writes an all-grey screen (black, "LOADING...") as grey levels
        return None, 0
    rows, cols = np.nonzero(_like(image[..., :3].astype(float), COLOURS["ellipse"]))
    return np.array([cols.mean(), rows.mean()]) if rows.size else None, rows.size


@pytest.mark.slow
@pytest.mark.render
def test_the_viewer_shows_a_moving_obstacle_move(tmp_path):
    """One ellipse circling (ω = 0.5 rad/s, radius 6 m) away from the robot's way: once the window
    shows it, later screenshots show it moved (its pixels' centre 15+ px away; a fixed ellipse
    never moves, so no wait makes this pass without the motion)."""
    if not (shutil.which("Xvfb") and shutil.which("import")):
        pytest.skip("needs Xvfb and ImageMagick's import (bash tools/setup-gl.sh installs them)")
    ellipse = (
        "{center: [12.0, 32.0], axes: [3.0, 2.0], angle: 0.0,"
        " motion: {type: circle, center: [12.0, 38.0], omega: 0.5}}"
    )
    config = tmp_path / "circling.yaml"
    config.write_text(f"obstacles:\n  ellipses:\n  - {ellipse}\n")
    server, display = _start_xvfb()
    viewer = _view(display, str(config), "--duration", "300")
    shot = tmp_path / "viewer.png"

    def ellipse_now():
        subprocess.run(["import", "-display", display, "-window", "root", str(shot)], check=True, timeout=30)
        return _red_centre(iio.imread(shot))

    first, later, moved, err = None, None, 0.0, ""
    try:
        deadline = time.monotonic() + 240  # a hang guard only: the loop ends when it has moved
        while time.monotonic() < deadline and viewer.poll() is None and moved <= 15.0:
            time.sleep(1)
            centre, count = ellipse_now()
            if count < 200:  # not (or no longer) showing the ellipse: black, "LOADING..."
                continue
            if first is None:
                first = centre
            later, moved = centre, float(np.hypot(*(centre - first)))
    finally:
        try:
            viewer.kill()
            _, err = viewer.communicate(timeout=30)
        finally:
            server.kill()
            server.wait(timeout=30)
    assert first is not None, f"no ellipse in any screenshot: {err[-500:]}"
    print(f"the ellipse's pixels moved {moved:.1f} px ({first.round(1)} -> {later.round(1)})")
    assert moved > 15.0
