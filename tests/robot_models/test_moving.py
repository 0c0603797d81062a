"""Theorem 1 with moving obstacles: ∂L/∂t against finite differences in t, and
L̇ = −Σ δ_r ν_r² + ∂L/∂t along the closed-loop vector field (the cancelling controller: less)."""

import numpy as np
import pytest
from helpers import chain_config, random_legal_states

import mm_mujoco as mm
from mm_mujoco.lbcs import motion, potentials
from mm_mujoco.robot_models.moving import CANCEL_EPS, MovingLoop

MOTIONS = {
    "linear": {"type": "linear", "velocity": [0.3, -0.2]},
    "circle": {"type": "circle", "center": [20.0, 22.0], "omega": 0.2},
    "spin": {"spin": 0.4},
    "path": {"type": "path", "waypoints": [[26.0, 20.0], [26.0, 26.0]], "speed": 0.5},
}


def _scenario(kind, compensation="none"):
    ellipses = [
        {"center": [20.0, 20.0], "axes": [2.5, 1.0], "angle": 0.3, "motion": MOTIONS[kind]},
        {"center": [12.0, 30.0], "axes": [1.0, 2.0], "angle": 1.0},
    ]
    rods = [
        {"start": [30.0, 12.0], "end": [33.0, 14.0], "motion": {"type": "linear", "velocity": [-0.4, 0.1]}}
    ]
    return mm.load_scenario({"obstacles": {"ellipses": ellipses, "rods": rods, "compensation": compensation}})


def _lyapunov_at(scenario, t, x):
    pose = motion.scenario_poses(scenario, t)
    return potentials.lyapunov(motion.posed_params(scenario.params, pose), x).value


@pytest.mark.parametrize("kind", sorted(MOTIONS))
def test_dldt_matches_a_finite_difference_in_t(kind):
    sc = _scenario(kind)
    loop = MovingLoop(sc)
    checked = 0
    for x in random_legal_states(sc, 40, seed=2):
        for t in (0.7, 3.1):
            analytic = loop.dldt(t, x)
            h = 1e-5
            numeric = (_lyapunov_at(sc, t + h, x) - _lyapunov_at(sc, t - h, x)) / (2 * h)
            scale = max(1.0, abs(_lyapunov_at(sc, t, x)))
            assert analytic == pytest.approx(numeric, rel=1e-5, abs=1e-7 * scale)
            checked += abs(analytic) > 1e-6
    assert checked > 0  # some states see the obstacles move


def _ldot_along_field(sc, loop, t, x, h=1e-6):
    """d/dt L(t, x(t)) by central differences along the closed-loop field."""
    f = loop.rhs(t, x)
    plus = _lyapunov_at(sc, t + h, (x + h * f).astype(float))
    minus = _lyapunov_at(sc, t - h, (x - h * f).astype(float))
    return (plus - minus) / (2 * h)


@pytest.mark.parametrize("compensation", ["none", "cancel"])
def test_ldot_is_the_dissipation_plus_dldt_along_the_vector_field(compensation):
    sc = _scenario("linear", compensation)
    loop = MovingLoop(sc)
    model_delta = sc.delta
    n3 = sc.n + 3
    states = random_legal_states(sc, 30, seed=5)
    times = np.full(len(states), 2.0)
    u, lyap, ldot, minima, dldt = loop.signals(times, np.array(states))
    for i, x in enumerate(states):
        nu = x[n3:]
        dissipation = -float(np.sum(model_delta * nu * nu))
        expected = dissipation + dldt[i]
        if compensation == "cancel":
            g = potentials.lyapunov(motion.posed_params(sc.params, loop.at(2.0)[0]), x).g
            energy = float(np.sum(g * nu * nu))
            expected -= max(dldt[i], 0.0) * energy / (energy + CANCEL_EPS)
        scale = max(1.0, abs(dissipation), abs(dldt[i]))
        assert ldot[i] == pytest.approx(expected, abs=1e-9 * scale)
        assert _ldot_along_field(sc, loop, 2.0, x) == pytest.approx(ldot[i], rel=1e-4, abs=1e-6 * scale)


def test_cancel_takes_a_rising_dldt_out_where_nu_allows():
    sc = _scenario("linear", "cancel")
    loop = MovingLoop(sc)
    states = np.array(random_legal_states(sc, 60, seed=9))
    _, _, ldot, _, dldt = loop.signals(np.full(len(states), 2.0), states)
    fixed = MovingLoop(_scenario("linear")).signals(np.full(len(states), 2.0), states)[2]
    rising = dldt > 1e-6
    assert rising.any()
    assert np.all(ldot[rising] < fixed[rising])  # less than −Σδν² + ∂L/∂t
    assert np.all(ldot[~rising] == pytest.approx(fixed[~rising]))


def test_an_obstacle_faster_than_the_robot_ends_the_ode_run_at_a_barrier():
    # a 40 m wide ellipse sweeping down at 15 m/s onto a one-link robot at the lower wall: the
    # controller drives a speed to its bound (U → 0) or the obstacle reaches a body (EO → 0); the
    # run ends there and never records a state inside the moving obstacle
    ellipse = {
        "center": [20.0, 12.0],
        "axes": [20.0, 1.0],
        "angle": 0.0,
        "motion": {"type": "linear", "velocity": [0.0, -15.0]},
    }
    sc = mm.load_scenario(chain_config(1, obstacles={"ellipses": [ellipse]}, sim={"t_max": 8.0}))
    from mm_mujoco.ode.backend import simulate

    run = simulate(sc)
    assert run.outcome in ("collision", "constraint_violation"), run.message
    assert run.t[-1] < 0.75  # the ellipse's lower edge reaches the platform's disc by t ≈ 0.44 + 0.3
    loop = MovingLoop(sc)
    assert all(loop.family_minima(t, x)[1] > 0 for t, x in zip(run.t, run.state, strict=True))
    assert np.max(run.extra_arrays["dLdt_obstacles"]) > 0  # it closed in


def test_a_step_across_a_moving_obstacle_is_caught_inside_it():
    # a rod sweeping through the platform: clear at both ends of the interval, inside it half-way
    rod = {"start": [0.5, 10.0], "end": [8.0, 10.0], "motion": {"type": "linear", "velocity": [0.0, -4.0]}}
    sc = mm.load_scenario({"obstacles": {"rods": [rod]}})
    loop = MovingLoop(sc)
    x = sc.initial_state
    floors = np.zeros(5)
    ends = np.array([0.0, 2.8])  # the rod at y = 10 and y = -1.2 (reflected: 1.2), platform at y = 4.5
    assert not loop.crossed(ends, np.column_stack([x, x]), floors)
    assert loop.crossed(np.array([0.25, 1.4, 2.1]) * 1.0, np.column_stack([x, x, x]), floors)


def test_the_route_is_planned_on_the_fixed_obstacles_only():
    from mm_mujoco.guidance.planner import obstacle_mask

    wall = {"center": [25.0, 25.0], "axes": [3.0, 3.0], "angle": 0.0}
    fixed = mm.load_scenario({"obstacles": {"ellipses": [wall]}})
    moving = mm.load_scenario(
        {"obstacles": {"ellipses": [dict(wall, motion={"type": "linear", "velocity": [0.1, 0]})]}}
    )
    assert obstacle_mask(fixed, 0.5).any()
    assert not obstacle_mask(moving, 0.5).any()


def test_replanning_hands_over_to_a_route_around_the_obstacles_where_they_are():
    from mm_mujoco.config.load import bundled_config_path, load_yaml
    from mm_mujoco.ode.backend import simulate

    raw = load_yaml(bundled_config_path("moving_obstacles.yaml"))
    raw["guidance"]["replan"] = 4.0
    raw["sim"]["t_max"] = 9.0
    run = simulate(mm.load_scenario(raw))
    replans = run.extra_summary["replan_times"]
    assert [round(t) for t in replans] == [4, 8]  # every 4 s (the first step end past each)
    assert all(any(abs(s - t) < 1e-12 for s in run.extra_summary["switch_times"]) for t in replans)
    from mm_mujoco.errors import ConfigError

    with pytest.raises(ConfigError, match="guidance.replan: only with moving"):
        mm.load_scenario({"guidance": {"mode": "route", "replan": 5.0}})
