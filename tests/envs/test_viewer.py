"""``mm-mujoco view`` as a person meets it: without a display one line and exit 2; under a virtual X
display (Xvfb) a real window whose screenshot shows the scene, robot and obstacles."""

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
    result = subprocess.run([sys.executable, "-m", "mm_mujoco", "view", "--duration", "1"],
                            capture_output=True, text=True, env=env, timeout=120)  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "no display" in result.stderr


def test_an_unreachable_display_is_one_line_and_exit_2():
    result = subprocess.run([sys.executable, "-m", "mm_mujoco", "view", "--duration", "1"],
                            capture_output=True, text=True, env={**os.environ, "DISPLAY": ":987"},
                            timeout=120)  # fmt: skip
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
    result = subprocess.run([sys.executable, "-m", "mm_mujoco", "view", "--duration", "-1"],
                            capture_output=True, text=True, timeout=120)  # fmt: skip
    assert result.returncode == 2 and "--duration: must be > 0" in result.stderr


def test_route_points_are_empty_without_guidance():
    assert route_points(mm.load_scenario()).shape == (0, 2)


def _start_xvfb():
    """A private X server on a free display number (``-displayfd`` tells which)."""
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", SCREEN, "-nolisten", "tcp"],
                              pass_fds=(write,), stderr=subprocess.DEVNULL)  # fmt: skip
    os.close(write)
    with os.fdopen(read) as pipe:
        number = pipe.readline().strip()
    return server, f":{number}"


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
    return {"floor": grey.mean(), "obstacles": _like(rgb, COLOURS["ellipse"]).mean(),
            "robot": chassis.mean()}  # fmt: skip


@pytest.mark.slow
@pytest.mark.render
def test_the_viewer_window_shows_robot_and_obstacles(tmp_path):
    if not (shutil.which("Xvfb") and shutil.which("import")):
        pytest.skip("needs Xvfb and ImageMagick's import (bash tools/setup-gl.sh installs them)")
    server, display = _start_xvfb()
    shot = Path(os.environ.get("MM_VIEWER_SHOT", tmp_path / "viewer.png"))
    env = {**os.environ, "DISPLAY": display}
    viewer = subprocess.Popen([sys.executable, "-m", "mm_mujoco", "view", "--duration", "60"], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        seen = {"floor": 0.0, "obstacles": 0.0, "robot": 0.0}
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and viewer.poll() is None and min(seen.values()) == 0.0:
            time.sleep(2)  # until the window shows the scene, not black, "LOADING..." or a first view
            subprocess.run(["import", "-display", display, "-window", "root", str(shot)], check=True,
                           timeout=30)  # fmt: skip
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
