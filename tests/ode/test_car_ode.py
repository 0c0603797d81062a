"""The car model in the ODE backend with route guidance: legs, L per leg, outcomes."""

import numpy as np
import pytest
from helpers import assert_lyapunov_recomputed_and_monotone_per_leg, car_wall_scene

import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.robot_models import get_model
from mm_mujoco.runs.results import load_run, write_run

CAR = get_model("car")


@pytest.fixture(scope="module")
def car_run():
    return api.simulate(car_wall_scene("route"), "ode")


def test_guided_car_reaches_the_target_through_its_legs(car_run):
    assert car_run.outcome == "reached", car_run.message
    assert car_run.state.shape[1] == 2 * 3 + 6
    assert car_run.u.shape[1] == 3 + 1
    assert car_run.extra_summary["legs_completed"] == car_run.extra_summary["legs"] - 1
    assert np.all(car_run.minima > 0)


def test_lyapunov_never_rises_within_a_leg(car_run):
    """L of the active leg recomputed from the states with the car's own kernels."""
    run = car_run
    sc = run.scenario
    lyap = np.array([CAR.evaluate(CAR.kernel_args(sc, sc.params._replace(target=p)), x).L
                     for p, x in zip(run.extra_arrays["target"], run.state, strict=True)])  # fmt: skip
    assert_lyapunov_recomputed_and_monotone_per_leg(run, lyap)


def test_the_car_turns_only_as_a_car_can(car_run):
    """Along the run θ0(t) − θ0(0) = ∫ v0 tan φ / ℓ0 dt (trapezoids over the samples), the heading
    never turns faster than the lock allows, |φ| ≤ φ_s and |σ| ≤ 1."""
    run = car_run
    sc = run.scenario
    theta0, v0, phi = run.state[:, 2], run.state[:, 6], run.state[:, -2]
    rate = v0 * np.tan(phi) / sc.platform_length
    turned = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(run.t))])
    # (the trapezoids miss ~4e-3 rad in the first second, where v0 settles within a few samples)
    np.testing.assert_allclose(theta0 - theta0[0], turned, atol=1e-2)
    assert np.all(np.abs(rate) <= np.abs(v0) * np.tan(sc.phi_max) / sc.platform_length)
    assert np.abs(phi).max() <= sc.car.steer_limit * sc.phi_max
    assert np.abs(run.state[:, -1]).max() <= 1.0


def test_car_run_directory_names_its_columns(car_run, tmp_path):
    write_run(car_run, tmp_path)
    with np.load(tmp_path / "trajectory.npz") as data:
        assert tuple(data["state_names"]) == CAR.state_names(3)
        assert tuple(data["u_names"]) == CAR.u_names(3)
    again = load_run(tmp_path)
    assert again.scenario == car_run.scenario
    np.testing.assert_array_equal(again.state, car_run.state)


def test_rerun_from_the_resolved_scenario_is_bit_identical(car_run, tmp_path):
    mm.save_scenario(car_run.scenario, tmp_path / "scenario.yaml")
    again = api.simulate(mm.load_scenario(tmp_path / "scenario.yaml"), "ode")
    np.testing.assert_array_equal(again.state, car_run.state)


@pytest.mark.slow
def test_unguided_car_at_a_stall_point_ends_stalled_not_timeout():
    """Against the wall without a route the car reaches the paper's stall point and comes to rest
    there (the floor of N keeps φ_des and b continuous as G_v, G_w vanish)."""
    run = api.simulate(car_wall_scene("none"), "ode")
    assert run.outcome == "stalled", run.message


def test_car_figures_read_the_paper_layout_and_add_the_steering_figure(car_run, tmp_path):
    from mm_mujoco.report.plots import FIGURE_FILES, STEERING_FILE, paper_layout, run_figures

    written = run_figures(car_run, tmp_path)
    assert sorted(p.name for p in written) == sorted((*FIGURE_FILES, STEERING_FILE))
    view = paper_layout(car_run)
    n = car_run.scenario.n
    assert view.state.shape == (car_run.t.size, 2 * n + 5) and view.u.shape == (car_run.t.size, n + 2)
    yaw_rate = car_run.state[:, 6] * np.tan(car_run.state[:, -2]) / car_run.scenario.platform_length
    np.testing.assert_array_equal(view.state[:, n + 4], yaw_rate)
    np.testing.assert_array_equal(view.u[:, [0, 2, 3, 4]], car_run.u)
