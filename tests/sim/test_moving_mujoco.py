"""Moving obstacles in MuJoCo: mocap bodies on the lbcs.motion schedule, read back by the controller."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from helpers import chain_config

import mm_mujoco as mm
from mm_mujoco.lbcs.kinematics import end_effector_from_base
from mm_mujoco.lbcs.motion import scenario_poses
from mm_mujoco.lbcs.potentials import family_minima
from mm_mujoco.sim import backend as mujoco_backend
from mm_mujoco.sim import mjcf, moving
from mm_mujoco.sim.backend import ClosedLoop, simulate

ELLIPSE = {"center": [20.0, 30.0], "axes": [2.0, 0.7], "angle": 0.4}
ROD = {"start": [35.0, 12.0], "end": [37.0, 13.0]}
V = (0.25, -0.15)  # [m/s] the ellipse's linear motion (no wall within the times below)
CIRCLE = {"type": "circle", "center": [34.0, 14.0], "omega": 0.2}  # the rod's midpoint about it
SPIN = 0.3  # [rad/s] the ellipse's turn
TIMES = (0.0, 1.7, 9.25, 31.0)


def two_movers(**extra):
    """One ellipse moving straight and turning, one rod circling, one fixed ellipse."""
    ellipse = ELLIPSE | {"motion": {"type": "linear", "velocity": list(V), "spin": SPIN}}
    rod = ROD | {"motion": CIRCLE}
    fixed = {"center": [10.0, 40.0], "axes": [1.0, 0.5], "angle": 0.0}
    return mm.load_scenario({"obstacles": {"ellipses": [fixed, ellipse], "rods": [rod]}} | extra)


def closed_form(t):
    """The moving ellipse's centre and angle, the rod's midpoint, at t (docs/moving_obstacles.md)."""
    centre = np.array(ELLIPSE["center"]) + np.array(V) * t
    mid0 = 0.5 * (np.array(ROD["start"]) + np.array(ROD["end"]))
    c = np.array(CIRCLE["center"])
    radius = np.linalg.norm(mid0 - c)
    phase = math.atan2(*(mid0 - c)[::-1]) + CIRCLE["omega"] * t
    return centre, ELLIPSE["angle"] + SPIN * t, c + radius * np.array([math.cos(phase), math.sin(phase)])


def yaw(quat):
    return 2.0 * math.atan2(quat[3], quat[0])


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_a_mocap_obstacle_is_where_the_schedule_says(platform):
    sc = two_movers()
    model = mjcf.compile_model(sc, platform)
    data = mujoco.MjData(model)
    ell = model.body(moving.body_name("ellipse", 1)).id
    rod = model.body(moving.body_name("rod", 0)).id
    assert model.body_mocapid[ell] >= 0 and model.body_mocapid[rod] >= 0
    assert model.geom("ellipse0").bodyid[0] == model.body("environment").id  # the fixed one
    for t in TIMES:
        moving.place_obstacles(model, data, sc, t)
        mujoco.mj_forward(model, data)
        centre, angle, mid = closed_form(t)
        np.testing.assert_allclose(data.xpos[ell], [*centre, 0.0], atol=1e-9)
        assert math.remainder(yaw(data.xquat[ell]) - angle, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
        np.testing.assert_allclose(data.xpos[rod], [*mid, sc.mujoco.height], atol=1e-9)
        # the geoms as a fixed model of the posed obstacles has them (the mesh frame included)
        posed = _posed_fixed(sc, t)
        fixed_model = mjcf.compile_model(posed, platform)
        fixed_data = mujoco.MjData(fixed_model)
        mujoco.mj_forward(fixed_model, fixed_data)
        for name in ("ellipse0", "ellipse1", "rod0"):
            a, b = model.geom(name).id, fixed_model.geom(name).id
            np.testing.assert_allclose(data.geom_xpos[a], fixed_data.geom_xpos[b], atol=1e-9)
            np.testing.assert_allclose(data.geom_xmat[a], fixed_data.geom_xmat[b], atol=1e-9)


def _posed_fixed(sc, t):
    """The scenario with its obstacles fixed where they are at t."""
    pose = scenario_poses(sc, t)
    return dataclasses.replace(
        sc,
        ellipse_center=pose.ell_center,
        ellipse_angle=np.arctan2(pose.ell_rotation[:, 1], pose.ell_rotation[:, 0]),
        rod_start=pose.rod_start,
        rod_end=pose.rod_end,
        ellipse_motion=(),
        rod_motion=(),
    )


def test_a_fixed_layout_has_no_mocap_body_and_its_model_is_unchanged():
    sc = two_movers()
    fixed = dataclasses.replace(sc, ellipse_motion=(), rod_motion=())
    xml = mjcf.model_xml(fixed)
    assert "mocap" not in xml and "moving_" not in xml
    assert mjcf.compile_model(fixed).nmocap == 0
    assert mjcf.compile_model(sc).nmocap == 2


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_the_controller_reads_the_obstacles_from_the_mujoco_state(platform):
    sc = two_movers(sim={"t_max": 5.0})
    loop = ClosedLoop(sc, platform)
    p = sc.params
    slots = {
        name: [i for i, a in enumerate(loop.params) if a is loop.obstacles[name]] for name in loop.obstacles
    }
    assert all(len(s) == 1 for s in slots.values())  # the controller's own arrays, written in place
    for k in (1, 777, 2500):
        loop.advance(k)
        assert loop.k == k
        d = loop.data
        ell = loop.model.body_mocapid[loop.model.body(moving.body_name("ellipse", 1)).id]
        rod = loop.model.body_mocapid[loop.model.body(moving.body_name("rod", 0)).id]
        centre = loop.params[slots["ell_center"][0]]
        rotation = loop.params[slots["ell_rotation"][0]]
        start, end = loop.params[slots["rod_start"][0]], loop.params[slots["rod_end"][0]]
        # the moving ones: as mjData's mocap bodies have them now
        np.testing.assert_array_equal(centre[1], d.mocap_pos[ell, :2])
        angle = yaw(d.mocap_quat[ell])
        np.testing.assert_allclose(rotation[1], [math.cos(angle), math.sin(angle)], atol=1e-15)
        np.testing.assert_allclose(0.5 * (start[0] + end[0]), d.mocap_pos[rod, :2], atol=1e-12)
        np.testing.assert_allclose(end[0] - start[0], p.rod_end[0] - p.rod_start[0], atol=1e-12)
        # ... which is the schedule at this step's time; the fixed one where it was
        c, a, mid = closed_form(k * sc.mujoco.timestep)
        np.testing.assert_allclose(centre[1], c, atol=1e-9)
        np.testing.assert_allclose(rotation[1], [math.cos(a), math.sin(a)], atol=1e-9)
        np.testing.assert_allclose(0.5 * (start[0] + end[0]), mid, atol=1e-9)
        np.testing.assert_array_equal(centre[0], p.ell_center[0])
        np.testing.assert_array_equal(rotation[0], p.ell_rotation[0])
        # the avoidance checks read the same arrays
        assert any(a is loop.obstacles["ell_center"] for a in loop.avoid_args)


def needle_onto_a_parked_robot(back: float = 0.3, speed: float = 1.5):
    """A needle-thin ellipse moving onto a parked chassis' corner: it touches it while every EO > 0
    (the paper's inflated ellipse misses the r-neighbourhood of an elongated one near its tips)."""
    heading = math.radians(21.0)
    tip = np.array([28.0, 25.0])  # where the ellipse centred at (25, 25), axes (3, 0.05), touches
    diagonal = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4)])
    centre = tip + 0.975 * diagonal
    rear = centre - 0.9 * np.array([math.cos(heading), math.sin(heading)])
    theta = [heading, 0.3, -0.5, -0.5]
    ee = end_effector_from_base(rear, np.array(theta), np.array([1.8, 0.8, 0.8, 0.8]))
    ellipse = {
        "center": (np.array([25.0, 25.0]) - back * diagonal).tolist(),  # starts this far back
        "axes": [3.0, 0.05],
        "angle": 0.0,
        "motion": {"type": "linear", "velocity": (speed * diagonal).tolist()},
    }
    raw = chain_config(
        3,
        initial={"ee": ee.tolist(), "theta": theta, "v0": 0.0, "omega": [0.0] * 4},
        obstacles={"ellipses": [ellipse]},
    )
    return mm.load_scenario(raw, overrides=[("sim.t_max", 1.0)])


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_a_moving_obstacle_driven_into_a_parked_robot_is_a_contact(platform):
    sc = needle_onto_a_parked_robot()
    loop = ClosedLoop(sc, platform)
    assert loop.robot_contacts() == 0
    code, going_on = mujoco_backend.SAMPLE, (mujoco_backend.SAMPLE, mujoco_backend.CHECK)
    while code in going_on and loop.k < 500:  # CHECK: a slow state, for the outcome rules
        code = loop.step_control(np.zeros(sc.n + 2))  # parked: no acceleration asked
    assert code == mujoco_backend.CONTACT
    assert loop.contact_names() == ["chassis_box – ellipse0"]
    assert 0.1 < loop.k * sc.mujoco.timestep < 0.25  # when the needle reaches the corner (0.2 s)
    assert family_minima(sc.params._replace(**loop.obstacles), loop.state)[1] > 0


def test_the_wheeled_car_hit_by_a_moving_obstacle_ends_in_collision_by_contact():
    """The car cannot get away in time (the ideal platform, with no wheels to slip, does)."""
    run = simulate(needle_onto_a_parked_robot(), "wheeled")
    assert run.outcome == "collision"
    assert run.message.startswith("contact chassis_box – ellipse0 at t = ")
    assert run.t_final > 0.1  # the obstacle came to the robot
    assert run.recording.contacts[-1] > 0 and run.recording.contacts[0] == 0


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_a_moving_run_is_bit_identical_when_rerun(platform):
    sc = two_movers(sim={"t_max": 3.0})
    a, b = simulate(sc, platform), simulate(sc, platform)
    assert a.outcome == b.outcome
    for name in ("mocap_pos", "mocap_quat", "dLdt_obstacles"):
        assert np.array_equal(a.extra_arrays[name], b.extra_arrays[name])
    assert np.array_equal(a.state, b.state) and np.array_equal(a.Ldot, b.Ldot)
    assert a.extra_arrays["mocap_pos"].shape == (a.t.size, 2, 3)
    # the recorded bodies are the schedule at each sample's time
    np.testing.assert_allclose(a.extra_arrays["mocap_pos"][-1, 0, :2], closed_form(a.t[-1])[0], atol=1e-9)


def bundled_moving(**overrides):
    config = mm.config.bundled_config_path("moving_obstacles.yaml")
    return mm.load_scenario(config, overrides=list(overrides.items()))


def test_the_cancelling_controller_acts_in_the_compiled_loop():
    """u applied = the controller's u with the cancelling Δu (docs/moving_obstacles.md), which the
    run's own post-hoc u has, and not u − Δu, wherever Δu is not negligible."""
    from mm_mujoco.robot_models.moving import CANCEL_EPS, MovingLoop, cancel_term

    sc = bundled_moving(**{"sim.t_max": 4.0, "obstacles.compensation": "cancel", "mujoco.platform": "ideal"})
    run = simulate(sc)
    ml = MovingLoop(sc)
    du = np.array(
        [
            cancel_term(x[sc.n + 3 :], ml.model.control_kernel(x, *ml.at(t)[1])[2], ml.dldt(t, x), CANCEL_EPS)
            for t, x in zip(run.t, run.state, strict=True)
        ]
    )
    acting = (np.abs(du).max(axis=1) > 1e-2) & (run.t > 1.0)  # after the stiff start (sub-steps)
    assert acting.sum() > 10
    applied = run.recording.u_applied[acting]
    np.testing.assert_allclose(applied, run.u[acting], rtol=0, atol=1e-9)
    assert np.all(np.abs(applied - (run.u - du)[acting]).max(axis=1) > 1e-2)


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_replanning_happens_when_the_ode_backend_replans(platform):
    sc = bundled_moving(**{"guidance.replan": 4.0, "sim.t_max": 9.0, "mujoco.platform": platform})
    run = simulate(sc)
    replans = run.extra_summary["replan_times"]
    assert replans == [4.0, 8.0]  # the first physics step at or past each multiple of 4 s
    assert all(t in run.extra_summary["switch_times"] for t in replans)
