"""Moving obstacles: each motion type's closed form, config validation, random draws, round trip."""

import math

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.errors import ConfigError
from mm_mujoco.lbcs.motion import scenario_poses
from mm_mujoco.scenario import scenario_to_dict

ELLIPSE = {"center": [20.0, 20.0], "axes": [2.0, 1.0], "angle": 0.0}
ROD = {"start": [30.0, 10.0], "end": [32.0, 10.0]}


def _scenario(ellipse_motion=None, rod_motion=None, **obstacles):
    ellipse = dict(ELLIPSE, **({"motion": ellipse_motion} if ellipse_motion else {}))
    rod = dict(ROD, **({"motion": rod_motion} if rod_motion else {}))
    return mm.load_scenario({"obstacles": {"ellipses": [ellipse], "rods": [rod], **obstacles}})


def test_linear_reflects_at_the_walls_by_its_bounding_box():
    # ellipse A = 2 along x: its centre turns at x = 50 − 2 = 48; 20 + 1·t reaches 48 at t = 28
    sc = _scenario({"type": "linear", "velocity": [1.0, 0.0]})
    for t, x, vx in (
        (10.0, 30.0, 1.0),
        (28.0, 48.0, 1.0),
        (30.0, 46.0, -1.0),
        (72.0, 4.0, -1.0),
        (80.0, 8.0, 1.0),
    ):
        pose = scenario_poses(sc, t)
        assert pose.ell_center[0] == pytest.approx([x, 20.0], abs=1e-12)
        assert pose.ell_velocity[0] == pytest.approx([vx, 0.0], abs=1e-12)


def test_a_rod_moves_rigidly_and_reflects_by_its_own_extent():
    # rod midpoint (31, 10), half-extent in y 0: 10 − 0.5 t reaches y = 0 at t = 20
    sc = _scenario(rod_motion={"type": "linear", "velocity": [0.0, -0.5]})
    pose = scenario_poses(sc, 24.0)
    assert pose.rod_start[0] == pytest.approx([30.0, 2.0], abs=1e-12)
    assert pose.rod_end[0] == pytest.approx([32.0, 2.0], abs=1e-12)
    assert pose.rod_velocity[0] == pytest.approx([0.0, 0.5], abs=1e-12)
    assert pose.ell_center[0] == pytest.approx(ELLIPSE["center"])  # the ellipse stays


def test_linear_segment_goes_back_and_forth():
    sc = _scenario({"type": "linear", "velocity": [0.0, 0.5], "segment": 4.0})
    for t, y, vy in ((4.0, 22.0, 0.5), (10.0, 23.0, -0.5), (15.0, 20.5, -0.5), (17.0, 20.5, 0.5)):
        pose = scenario_poses(sc, t)
        assert pose.ell_center[0] == pytest.approx([20.0, y], abs=1e-12)
        assert pose.ell_velocity[0] == pytest.approx([0.0, vy], abs=1e-12)


def test_circle_closed_form():
    sc = _scenario({"type": "circle", "center": [17.0, 20.0], "omega": 0.25})  # R = 3, φ0 = 0
    for t in (0.0, 1.3, 7.0, 40.0):
        pose = scenario_poses(sc, t)
        phase = 0.25 * t
        assert pose.ell_center[0] == pytest.approx(
            [17 + 3 * math.cos(phase), 20 + 3 * math.sin(phase)], abs=1e-12
        )
        assert pose.ell_velocity[0] == pytest.approx(
            [-0.75 * math.sin(phase), 0.75 * math.cos(phase)], abs=1e-12
        )


@pytest.mark.parametrize("loop", [True, False])
def test_path_looped_or_back_and_forth(loop):
    # a square 20,20 → 24,20 → 24,23 (then back to the start: 5 m, or back along the path)
    sc = _scenario({"type": "path", "waypoints": [[24.0, 20.0], [24.0, 23.0]], "speed": 1.0, "loop": loop})
    assert scenario_poses(sc, 2.0).ell_center[0] == pytest.approx([22.0, 20.0], abs=1e-12)
    assert scenario_poses(sc, 5.0).ell_center[0] == pytest.approx([24.0, 21.0], abs=1e-12)
    pose = scenario_poses(sc, 9.5)
    if loop:  # 2.5 m along the closing edge (24,23) → (20,20), length 5
        assert pose.ell_center[0] == pytest.approx([22.0, 21.5], abs=1e-12)
        assert pose.ell_velocity[0] == pytest.approx([-0.8, -0.6], abs=1e-12)
        assert scenario_poses(sc, 12.0 + 2.0).ell_center[0] == pytest.approx([22.0, 20.0], abs=1e-12)
    else:  # 2.5 m back from the end: (24, 23) → (24, 20.5)
        assert pose.ell_center[0] == pytest.approx([24.0, 20.5], abs=1e-12)
        assert pose.ell_velocity[0] == pytest.approx([0.0, -1.0], abs=1e-12)


def test_an_ellipse_turns_at_its_spin():
    sc = _scenario({"spin": 0.5})
    pose = scenario_poses(sc, 3.0)
    assert pose.ell_rotation[0] == pytest.approx([math.cos(1.5), math.sin(1.5)], abs=1e-12)
    assert pose.ell_center[0] == pytest.approx(ELLIPSE["center"])
    assert pose.ell_spin[0] == 0.5


def test_resolved_yaml_records_every_motion():
    sc = _scenario({"type": "path", "waypoints": [[24.0, 20.0]], "speed": 0.3, "loop": False, "spin": -0.1},
                   {"type": "circle", "center": [31.0, 12.0], "omega": 0.2}, compensation="cancel")  # fmt: skip
    again = mm.load_scenario(scenario_to_dict(sc))
    assert again == sc
    assert again.ellipse_motion == sc.ellipse_motion and again.rod_motion == sc.rod_motion
    assert again.compensation == "cancel"
    for t in (0.0, 3.3, 17.0):
        assert np.array_equal(scenario_poses(again, t).ell_center, scenario_poses(sc, t).ell_center)


def test_a_fixed_scenario_writes_no_motion_keys(paper_scenario):
    written = scenario_to_dict(paper_scenario)["obstacles"]
    assert "compensation" not in written
    assert not any("motion" in item for item in written["ellipses"] + written["rods"])
    assert not paper_scenario.moving


RANDOM = {"seed": 4, "ellipses": 20, "rods": 20}


def test_random_moving_is_reproducible_and_keeps_the_layout():
    fixed = mm.load_scenario({"obstacles": {"random": RANDOM}})
    moving = {"random": dict(RANDOM, moving={"fraction": 0.25, "speed": [0.1, 0.3]})}
    a, b = (mm.load_scenario({"obstacles": moving}) for _ in range(2))
    assert a == b
    for name in ("ellipse_center", "ellipse_axes", "ellipse_angle", "rod_start", "rod_end", "rod_sigma"):
        assert np.array_equal(getattr(a, name), getattr(fixed, name))
    motions = [m for m in (*a.ellipse_motion, *a.rod_motion) if m is not None]
    assert len(motions) == 10
    speeds = [math.hypot(*m.velocity) for m in motions]
    assert all(0.1 <= s <= 0.3 for s in speeds)
    other = mm.load_scenario({"obstacles": {"random": dict(moving["random"], seed=5)}})
    assert other.ellipse_motion != a.ellipse_motion or other.rod_motion != a.rod_motion


@pytest.mark.parametrize(
    "motion, fragment",
    [
        ({"type": "jump"}, "obstacles.ellipses[0].motion.type: 'jump' is not one of"),
        ({"velocity": [1, 0]}, "obstacles.ellipses[0].motion.type: missing"),
        ({"type": "linear"}, "obstacles.ellipses[0].motion.velocity: missing"),
        ({"type": "linear", "velocity": [30, 0]}, "obstacles.ellipses[0].motion.velocity: must be <= 20 m/s"),
        ({"type": "linear", "velocity": [1, 0], "omega": 1}, "motion.omega: not a key of type linear"),
        ({"type": "linear", "velocity": [1, 0], "segment": -1}, "motion.segment: must be >= 0"),
        ({"type": "circle", "center": [20, 20], "omega": 1}, "motion.center: is the obstacle's own start"),
        ({"type": "circle", "center": [60, 20], "omega": 1}, "motion.center: [60.0, 20.0] is outside"),
        ({"type": "circle", "center": [10, 20], "omega": 11}, "motion.omega: |11| exceeds 10 rad/s"),
        ({"type": "circle", "center": [10, 20], "omega": 3}, "motion.omega (× radius 10 m): must be <= 20"),
        ({"type": "path", "waypoints": [], "speed": 1}, "motion.waypoints: expected 1..1000 points"),
        ({"type": "path", "waypoints": [[20, 20]], "speed": 1}, "motion.waypoints: edge 0 has zero length"),
        ({"type": "path", "waypoints": [[21, 20]], "speed": -1}, "motion.speed: must be >= 0"),
        (
            {"type": "path", "waypoints": [[21, 20]], "speed": 1, "loop": "yes"},
            "motion.loop: expected true or false",
        ),
        ({"type": "linear", "velocity": [1, "x"]}, "motion.velocity[1]: expected a number"),
        ([1, 2], "obstacles.ellipses[0].motion: expected a mapping"),
    ],
)
def test_bad_motion_names_the_key(motion, fragment):
    with pytest.raises(ConfigError, match=None) as info:
        _scenario(motion)
    assert fragment in str(info.value)


def test_bad_motion_keys_and_blocks_name_the_key():
    with pytest.raises(ConfigError, match=r"obstacles.rods\[0\].motion.spin: only an ellipse turns"):
        _scenario(rod_motion={"type": "linear", "velocity": [0, 1], "spin": 1.0})
    with pytest.raises(ConfigError, match=r"obstacles.ellipses\[0\].motion.sped: unknown key"):
        _scenario({"type": "path", "sped": 1})
    with pytest.raises(ConfigError, match=r"obstacles.compensation: 'some' is not one of none, cancel"):
        _scenario(compensation="some")
    for moving, fragment in (({"fraction": 2, "speed": [0, 1]}, "moving.fraction: expected a number in [0, 1]"),
                             ({"fraction": 0.5, "speed": [1, 0]}, "moving.speed: expected [min, max]"),
                             ({"fraction": 0.5}, "obstacles.random.moving: expected a mapping"),
                             ({"fraction": 0.5, "speed": [0, 1], "x": 1}, "obstacles.random.moving.x: unknown key")):  # fmt: skip
        with pytest.raises(ConfigError) as info:
            mm.load_scenario({"obstacles": {"random": dict(RANDOM, moving=moving)}})
        assert fragment in str(info.value)


def test_bad_motion_is_one_line_exit_2(tmp_path):
    import subprocess
    import sys

    (tmp_path / "bad.yaml").write_text(
        "obstacles:\n  ellipses:\n  - {center: [20, 20], axes: [2, 1], angle: 0, motion: {type: linear, velocity: [99, 0]}}\n"
    )
    result = subprocess.run([sys.executable, "-m", "mm_mujoco", "run", "bad.yaml", "--out", "o"], cwd=tmp_path,
                            capture_output=True, text=True, env={**__import__("os").environ})  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert "obstacles.ellipses[0].motion.velocity" in result.stderr
