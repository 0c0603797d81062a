"""The car model in the MuJoCo backend: each platform tracks the model's own states.

The near scene puts the target behind and to the left of the car (13 s in the ODE), so the gear
goes to reverse and the steering sweeps most of its range: a short run that exercises all of it.
"""

import json
import math

import numpy as np
import pytest
from helpers import near_scene

import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.fidelity.metrics import discrete_frechet
from mm_mujoco.robot_models import get_model
from mm_mujoco.runs.results import load_run, write_run
from mm_mujoco.sim.platforms import platform_names

CAR = get_model("car")


@pytest.fixture(scope="module")
def near():
    return near_scene()


@pytest.fixture(scope="module")
def ode_run(near):
    return api.simulate(near, "ode")


@pytest.fixture(scope="module")
def mj_runs(near):
    return {p: api.simulate(near, "mujoco", platform=p) for p in platform_names()}


@pytest.mark.parametrize("platform", platform_names())
def test_each_platform_has_its_car_kernels_chosen_by_type(platform, near):
    from mm_mujoco.robot_models import loop as model_loop
    from mm_mujoco.sim.loop import ClosedLoop
    from mm_mujoco.sim.platforms import base

    car, paper = ClosedLoop(near, platform, capacity=3), ClosedLoop(mm.load_scenario(), platform, capacity=3)
    assert type(car.pmodel) in base._HOOKS and type(car.mk) in model_loop._HOOKS
    assert type(car.pmodel) is not type(paper.pmodel) and type(car.mk) is not type(paper.mk)
    assert car.recording.state.shape[1] == 2 * near.n + 6 and car.ls.u.shape == (near.n + 1,)


@pytest.mark.parametrize("platform", platform_names())
def test_car_reaches_a_near_target_reversing_like_its_ode(platform, mj_runs, ode_run):
    run = mj_runs[platform]
    n = run.scenario.n
    assert run.outcome == ode_run.outcome == "reached", run.message
    assert run.state.shape[1] == 2 * n + 6 and run.u.shape[1] == n + 1
    assert run.state[:, -1].min() < -0.9  # the gear went to reverse (and so did the ODE's)
    assert ode_run.state[:, -1].min() < -0.9
    assert np.all(run.minima > 0)
    assert run.summary()["max_contacts"] == 0
    assert discrete_frechet(run.state[:, :2], ode_run.state[:, :2]) < 0.2  # [m] the car's fidelity target
    assert run.t[-1] == pytest.approx(ode_run.t[-1], rel=0.05)


def test_wheeled_steering_actuators_follow_the_models_phi(mj_runs):
    """ctrl of each front wheel is Ackermann of the bicycle curvature tan φ/ℓ0 at every sample,
    the recorded steering angle is φ, the hinges track it, the heading turns at v0 tan φ/ℓ0."""
    from mm_mujoco.sim.platforms.wheeled import STEER
    from mm_mujoco.sim.vehicle import ackermann

    run = mj_runs["wheeled"]
    sc = run.scenario
    rec = run.recording
    phi, v0 = run.state[:, -2], run.state[:, sc.n + 3]
    kappa = np.tan(phi) / sc.platform_length
    wheels = np.array([ackermann(k, sc.platform_length, sc.platform_width) for k in kappa])
    columns = [rec.actuators.index(name) for name in STEER]
    # ctrl is written after the sample's φ step; the φ of the row is the one commanded
    np.testing.assert_allclose(rec.ctrl[:, columns], wheels, atol=1e-12)
    np.testing.assert_array_equal(rec.platform_arrays.steer, phi)
    assert np.abs(phi).max() <= sc.car.steer_limit * sc.phi_max
    theta0 = run.state[:, 2]
    rate = v0 * kappa
    turned = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(run.t))])
    # [rad] measured 0.036 over a 0.9 rad turn (the tyres slip a little)
    assert np.abs(theta0 - theta0[0] - turned).max() < 0.05
    assert np.ptp(theta0) > 0.5


def test_ideal_yaw_rate_is_the_cars_v0_tan_phi_over_l0(near):
    """Step by step: the yaw rate after each physics step is v0' tan φ / ℓ0 with v0' the rear
    axle's speed after the step and φ the model's steering angle of the step (no sideslip)."""
    from mm_mujoco.sim.loop import ClosedLoop
    from mm_mujoco.sim.platforms.ideal import YAW_JOINT

    loop = ClosedLoop(near, "ideal")
    yaw_dof = int(loop.model.joint(YAW_JOINT).dofadr[0])
    n = near.n
    phi_prev, checked, largest = None, 0, 0.0
    for k in range(3000):  # 6 s: the reverse and the first hard turn
        loop.advance(k)
        if phi_prev is not None:
            expected = loop.state[n + 3] * math.tan(phi_prev) / near.platform_length
            np.testing.assert_allclose(loop.data.qvel[yaw_dof], expected, rtol=1e-9, atol=1e-12)
            assert abs(loop.lateral_slip) < 1e-9
            largest = max(largest, abs(expected))
            checked += 1
        phi_prev = loop.state[-2]
    assert checked == 2999 and largest > 0.3  # [rad/s] it did turn


def test_car_mujoco_run_directory_names_its_columns_and_reruns_bit_identically(mj_runs, tmp_path):
    run = mj_runs["wheeled"]
    write_run(run, tmp_path)
    with np.load(tmp_path / "trajectory.npz") as data:
        assert tuple(data["state_names"]) == CAR.state_names(3)
        assert tuple(data["u_names"]) == CAR.u_names(3)
    again = load_run(tmp_path)
    np.testing.assert_array_equal(again.state, run.state)
    rerun = api.simulate(mm.load_scenario(tmp_path / "scenario.yaml"), "mujoco", platform="wheeled")
    np.testing.assert_array_equal(rerun.state, run.state)


def test_cli_compare_works_on_a_car_scenario(near, tmp_path):
    from mm_mujoco.cli import main

    mm.save_scenario(near, tmp_path / "car.yaml")
    assert main(["compare", str(tmp_path / "car.yaml"), "--out", str(tmp_path / "cmp")]) == 0
    data = json.loads((tmp_path / "cmp" / "fidelity.json").read_text())
    for platform in platform_names():
        entry = data["platforms"][platform]
        assert entry["outcome"] == {"ode": "reached", "mujoco": "reached", "agree": True}
    assert (tmp_path / "cmp" / "fidelity.md").read_text().strip()


@pytest.mark.slow
def test_guided_car_in_wheeled_mujoco_reaches_through_its_legs():
    """Route guidance legs with the car model in MuJoCo (the wall scene of test_car_ode)."""
    from helpers import car_wall_scene

    scenario = car_wall_scene("route")
    run = api.simulate(scenario, "mujoco", platform="wheeled")
    assert run.outcome == "reached", run.message
    assert run.extra_summary["legs_completed"] == run.extra_summary["legs"] - 1
    np.testing.assert_array_equal(run.extra_arrays["target"][-1], scenario.guidance.waypoints[-1])
    assert run.summary()["max_contacts"] == 0


# ---------------------------------------------------------------- video: steering and gear
def test_the_steering_overlay_shows_phi_and_the_gear_of_each_sample(mj_runs):
    from mm_mujoco.fidelity.signals import platform_centres, wrap
    from mm_mujoco.render import video as render
    from mm_mujoco.render.steering import FORWARD_RGBA, REVERSE_RGBA, SteeringOverlay
    from mm_mujoco.sim.loop import load_physics

    run = mj_runs["wheeled"]
    sc = run.scenario
    model, _ = load_physics(sc, "wheeled")
    steering = [o for o in render.default_overlays(sc, model) if isinstance(o, SteeringOverlay)]
    assert len(steering) == 1
    samples = render.run_samples(run, model)
    reversing = int(np.argmax(run.state[:, -1] < -0.5))
    for i, word, rgba in ((reversing, "REVERSE", REVERSE_RGBA), (run.t.size - 1, "forward", FORWARD_RGBA)):
        state = run.state[i]
        items = steering[0].frame(samples, i)
        rows = dict(items.rows)
        assert rows["gear"].startswith(word)
        assert rows["steering angle"].startswith(f"{math.degrees(state[-2]):+.1f} deg")
        (line,) = items.geoms
        assert line.rgba == rgba
        start, end = line.points[:, :2]
        assert abs(wrap(math.atan2(*(end - start)[::-1]) - state[2] - state[-2])) < 1e-9  # along θ0 + φ
        centre = platform_centres(sc, state[None, :])[0]
        assert np.hypot(*(start - centre)) == pytest.approx(sc.platform_length / 2)  # the front axle
    paper = mm.load_scenario()
    paper_model, _ = load_physics(paper, "wheeled")
    assert not any(isinstance(o, SteeringOverlay) for o in render.default_overlays(paper, paper_model))


@pytest.mark.render
@pytest.mark.slow
def test_reversing_is_visible_in_the_video(tmp_path):
    """Red steering-line pixels in every frame while the gear is in reverse, none once it drives
    forward again (the line is cyan then)."""
    import dataclasses

    from helpers import decode

    from mm_mujoco.render import video as render

    sc = near_scene()
    sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, t_max=8.0))
    run = render.simulate_with_video(sc, tmp_path, size=(320, 240), fps=10, speed=2.0)
    frames = decode(tmp_path / "video.mp4")[0].astype(int)
    r, g, b = frames[..., 0], frames[..., 1], frames[..., 2]
    red = np.count_nonzero((r > 170) & (g < 90) & (b < 90), axis=(1, 2))
    frame_t = np.arange(len(frames)) * 0.2  # [s] of simulated time (fps 10, speed 2)
    gear = np.interp(frame_t, run.t, run.state[:, -1])
    assert np.all(red[(gear < -0.8)] > 0) and np.count_nonzero(gear < -0.8) >= 5
    assert np.all(red[(gear > 0.9) & (frame_t > 5.0)] == 0)
