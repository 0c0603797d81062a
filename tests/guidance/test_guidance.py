"""The guidance config block, its registry, and guided legs in both backends (ODE, MuJoCo)."""

import json

import numpy as np
import pytest
from helpers import assert_lyapunov_recomputed_and_monotone_per_leg, chain_config, leg_index

import mm_mujoco as mm
from mm_mujoco.config import load as config
from mm_mujoco.errors import ConfigError
from mm_mujoco.guidance import MODES, get_mode, mode_names, planner
from mm_mujoco.outcomes import Outcome


def test_default_is_mode_none_with_no_waypoints(paper_scenario):
    assert paper_scenario.guidance.mode == "none"
    assert paper_scenario.guidance.waypoints.shape == (0, 2)
    np.testing.assert_array_equal(get_mode("none").leg_targets(paper_scenario), [paper_scenario.target_center])


def test_registry_names_every_mode():
    assert mode_names() == ("none", "route") == MODES.names()
    with pytest.raises(KeyError, match="guidance.mode"):
        get_mode("zigzag")


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("guidance.mode", "zigzag", "guidance.mode"),
        ("guidance.on_stall", "wait", "guidance.on_stall"),
        ("guidance.on_stall", "detours", "detour"),
        ("guidance.grid", 0.0, "guidance.grid"),
        ("guidance.grid", 20.0, "guidance.grid"),
        ("guidance.margin", -1.0, "guidance.margin"),
        ("guidance.spacing", "far", "guidance.spacing"),
        ("guidance.switch_radius", -2, "guidance.switch_radius"),
        ("guidance.patience", -5.0, "guidance.patience"),
        ("guidance.patience", "long", "guidance.patience"),
        ("guidance.pull", 0.5, "guidance.pull: must be >= 1"),
        ("guidance.pull", "hard", "guidance.pull"),
        ("guidance.waypoints", [[10.0, 10.0], [49.0, 45.0]], "only with guidance.mode: route"),
        ("guidance.waypoints", "none", "guidance.waypoints"),
        ("guidance.colour", 1, "guidance.colour"),
    ],
)
def test_bad_guidance_is_one_line_naming_the_field(key, value, fragment):
    with pytest.raises(ConfigError, match=fragment.replace(".", r"\.")) as err:
        mm.load_scenario(overrides=[(key, value)])
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("waypoints", "fragment"),
    [([[10.0, 10.0], [40.0, 40.0]], "must be target.center"),
     ([[60.0, 10.0], [49.0, 45.0]], r"guidance.waypoints\[0\]: .* outside"),
     ([[10.0], [49.0, 45.0]], r"guidance.waypoints\[0\]")],
)  # fmt: skip
def test_recorded_waypoints_are_checked(waypoints, fragment):
    with pytest.raises(ConfigError, match=fragment):
        mm.load_scenario(overrides=[("guidance.mode", "route"), ("guidance.waypoints", waypoints)])


def test_route_is_planned_once_and_recorded_so_a_rerun_does_not_replan(tmp_path, monkeypatch):
    planned = mm.load_scenario(overrides=[("guidance.mode", "route")])
    assert planned.guidance.planning_time_s is not None
    assert planned.guidance.waypoints.shape[0] > 2
    assert not planned.guidance.waypoints.flags.writeable
    np.testing.assert_array_equal(planned.guidance.waypoints[-1], planned.target_center)
    config.save_scenario(planned, tmp_path / "scenario.yaml")

    def refuse(*args, **kwargs):
        raise AssertionError("replanned")

    monkeypatch.setattr("mm_mujoco.guidance.modes.plan_route", refuse)
    again = mm.load_scenario(tmp_path / "scenario.yaml")
    assert again == planned and again.guidance.planning_time_s is None
    np.testing.assert_array_equal(again.guidance.waypoints, planned.guidance.waypoints)


def test_a_scenario_with_no_route_is_a_config_error():
    raw = chain_config(3, obstacles={"rods": [{"start": [25.0, 0.0], "end": [25.0, 50.0]}]},
                       guidance={"mode": "route"})  # fmt: skip
    with pytest.raises(planner.NoRouteError, match="guidance: no route"):
        mm.load_scenario(raw)


# ---------------------------------------------------------------- guided legs in the ODE backend
def wall_scene(mode, t_max=400.0, **guidance):
    """A rod wall between start and target: the faithful controller stalls against it."""
    raw = chain_config(3, target={"center": [16.0, 6.0], "radius": 0.5},
                       obstacles={"rods": [{"start": [10.0, 0.0], "end": [10.0, 12.0]}]},
                       guidance={"mode": mode, **guidance}, sim={"t_max": t_max})  # fmt: skip
    return mm.load_scenario(raw)


@pytest.fixture(scope="module")
def guided_run():
    return simulate_ode(wall_scene("route"))


def simulate_ode(scenario):
    from mm_mujoco.ode import backend as ode

    return ode.simulate(scenario)


def test_guided_run_reaches_the_target_through_its_legs(guided_run):
    run = guided_run
    waypoints = run.scenario.guidance.waypoints
    assert run.outcome == "reached"
    assert run.extra_summary["legs"] == len(waypoints) > 2
    assert run.extra_summary["legs_completed"] == len(waypoints) - 1
    assert run.extra_summary["skipped_legs"] == []
    assert np.all(np.diff(run.extra_summary["switch_times"]) >= 0)
    assert run.extra_summary["route_length"] > 16.0


def test_target_per_sample_is_the_active_waypoint(guided_run):
    run = guided_run
    target = run.extra_arrays["target"]
    assert target.shape == (run.t.size, 2)
    np.testing.assert_array_equal(target, run.scenario.guidance.waypoints[leg_index(run)])
    np.testing.assert_array_equal(target[-1], run.scenario.target_center)


def test_hand_over_happens_at_the_switch_radius(guided_run):
    run = guided_run
    legs, radius = leg_index(run), run.scenario.guidance.switch_radius
    dist = np.hypot(*(run.state[:, :2] - run.extra_arrays["target"]).T)
    for j in range(legs.max()):
        assert dist[legs == j].min() >= radius - 0.05  # still approaching p_j
        first_next = np.argmax(legs == j + 1)
        assert np.hypot(*(run.state[first_next, :2] - run.scenario.guidance.waypoints[j])) < radius + 0.05


def test_lyapunov_never_rises_within_a_leg(guided_run):
    """L of the active leg recomputed from the states (Theorem 1 holds leg by leg)."""
    from mm_mujoco.lbcs.controller import evaluate

    run = guided_run
    params = run.scenario.params
    lyap = np.array([evaluate(params._replace(target=p), x).L
                     for p, x in zip(run.extra_arrays["target"], run.state, strict=True)])  # fmt: skip
    assert_lyapunov_recomputed_and_monotone_per_leg(run, lyap)


@pytest.mark.slow
def test_faithful_stalls_where_guided_arrives(guided_run):
    assert simulate_ode(wall_scene("none")).outcome == "stalled"
    assert guided_run.outcome == "reached"


@pytest.mark.parametrize(("on_stall", "outcome"), [("skip", "reached"), ("stop", "stalled")])
def test_a_stalled_intermediate_leg_is_skipped_or_ends_the_run(on_stall, outcome):
    # the first waypoint sits inside an ellipse: that leg can only stall
    raw = chain_config(3, target={"center": [20.0, 8.0], "radius": 0.5},
                       obstacles={"ellipses": [{"center": [12.0, 9.0], "axes": [1.0, 1.0], "angle": 0.0}]},
                       guidance={"mode": "route", "waypoints": [[12.0, 9.0], [20.0, 8.0]],
                                 "switch_radius": 0.5, "on_stall": on_stall},
                       sim={"t_max": 300.0, "stall_tol": 1e-2, "speed_tol": 0.05})  # fmt: skip
    run = simulate_ode(mm.load_scenario(raw))
    assert run.outcome == outcome
    if on_stall == "skip":
        assert run.extra_summary["skipped_legs"] == [0] and len(run.extra_summary["switch_times"]) == 1
    else:
        assert run.extra_summary["legs_completed"] == 0 and "leg 1 of 2" in run.message


def patient_legs(on_stall, patience=5.0):
    from mm_mujoco.guidance.legs import Legs

    raw = chain_config(3, target={"center": [40.0, 20.0], "radius": 0.5},
                       guidance={"mode": "route", "patience": patience, "on_stall": on_stall})  # fmt: skip
    raw["initial"]["ee"] = [20.0, 20.0]  # in the open: every detour candidate is clear
    return Legs.of(mm.load_scenario(raw))


def test_a_leg_with_no_progress_for_the_patience_is_skipped():
    """A car that cannot turn to its waypoint is never at rest by the stall rule (it circles,
    or waits for a yaw rate it cannot make): the patience rule hands over all the same."""
    legs = patient_legs("skip")
    state = legs.scenario.initial_state.copy()
    x0 = state[0]
    for k, t in enumerate(np.arange(0.0, 5.0, 0.5)):  # 4.5 s of ±0.02 m: no progress by PROGRESS_TOL
        state[0] = x0 + 0.02 * (-1) ** k
        assert legs.step_end(state, float(t), None) == (None, False)
    assert legs.step_end(state, 5.0, None) == (None, True)
    assert legs.active == 1 and legs.skipped == legs.no_progress == [0] and legs.switch_times == [5.0]
    assert legs.summary()["no_progress_legs"] == [0]
    # the clock restarts with the next leg, and real progress keeps it going
    for t in np.arange(5.5, 20.0, 0.5):
        state[0] += 0.1
        assert legs.step_end(state, float(t), None) == (None, False)
    assert legs.active == 1


def test_no_progress_under_on_stall_stop_ends_the_run_stalled():
    legs = patient_legs("stop")
    state = legs.scenario.initial_state.copy()
    assert legs.step_end(state, 0.0, None) == (None, False)
    ending, next_leg = legs.step_end(state, 5.0, None)
    assert ending.outcome == "stalled" and not next_leg
    assert "no progress in leg 1 of" in ending.message and "for 5 s" in ending.message
    assert legs.no_progress == [0] and legs.skipped == []


def test_on_stall_detour_drives_ahead_then_retries_the_waypoint():
    """A waypoint abeam of a stopped car: the detour point is ahead (the car turns while driving
    there), in clear sight, nearest the waypoint; then the same waypoint is the target again."""
    from mm_mujoco.guidance.legs import DETOUR_BEARINGS

    legs = patient_legs("detour")
    state = legs.scenario.initial_state.copy()
    waypoints = legs.targets.copy()
    state[2] = np.pi / 2  # heading +y, the route runs along +x: the waypoint is abeam
    assert legs.step_end(state, 0.0, None) == (None, False)
    assert legs.step_end(state, 5.0, None) == (None, True)
    reach = 2.0 * legs.scenario.guidance.switch_radius
    detour = legs.target
    assert legs.active == 1 and legs.detours == [1] and legs.skipped == [] and legs.no_progress == [0]
    assert np.hypot(*(detour - state[:2])) == pytest.approx(reach)
    bearing = np.arctan2(detour[1] - state[1], detour[0] - state[0]) - state[2]
    ahead_right = min(a for a in DETOUR_BEARINGS if abs(a) < np.pi / 2)
    assert bearing == pytest.approx(ahead_right)  # ahead, and turned the most towards the waypoint
    np.testing.assert_array_equal(legs.targets[2], waypoints[0])  # then the waypoint again
    np.testing.assert_array_equal(legs.targets[3:], waypoints[1:])
    np.testing.assert_array_equal(legs.arrays(np.array([1.0, 6.0]))["target"], [waypoints[0], detour])
    # a detour leg with no progress is skipped, not detoured again
    assert legs.step_end(state, 5.5, None) == (None, False)
    assert legs.step_end(state, 10.5, None) == (None, True)
    assert legs.active == 2 and legs.skipped == [1] and legs.detours == [1]
    # and so is the waypoint retried after its detour (one detour per waypoint)
    assert legs.step_end(state, 11.0, None) == (None, False)
    assert legs.step_end(state, 16.0, None) == (None, True)
    assert legs.active == 3 and legs.skipped == [1, 2] and legs.detours == [1]
    assert legs.summary()["detour_legs"] == [1] and legs.summary()["legs"] == len(waypoints) + 2


def test_a_detour_from_a_stall_inside_the_inflation_leaves_the_obstacle():
    """Stalled with the platform beside a rod (inside the inflation r0 + margin, so no line from it
    is clear of the inflation): a detour point still exists if its lines come no closer to an
    obstacle than the robot is now, so it leads away from the rod, never towards it."""
    from mm_mujoco.guidance.legs import Legs
    from mm_mujoco.guidance.planner import min_clearance_along

    raw = chain_config(3, target={"center": [40.0, 20.0], "radius": 0.5},
                       obstacles={"rods": [{"start": [5.0, 15.5], "end": [35.0, 15.5]}]},
                       guidance={"mode": "route", "patience": 5.0, "on_stall": "detour"})  # fmt: skip
    raw["initial"]["ee"] = [20.0, 20.0]
    legs = Legs.of(mm.load_scenario(raw))
    state = legs.scenario.initial_state.copy()
    state[2] = np.pi / 2  # heading away from the rod, the waypoint abeam
    starts = legs._starts(state)
    now = min(min_clearance_along(legs._grid(), p[None]) for p in starts)
    assert now < legs._inflation
    assert legs.step_end(state, 0.0, None) == (None, False)
    assert legs.step_end(state, 5.0, None) == (None, True)
    assert legs.detours == [1]
    detour = legs.target
    assert detour[1] > state[1] + 1.0  # away from the rod
    for start in starts:
        assert min_clearance_along(legs._grid(), np.array([start, detour])) >= now


def test_patience_zero_never_hands_over():
    legs = patient_legs("skip", patience=0.0)
    state = legs.scenario.initial_state.copy()
    assert all(legs.step_end(state, float(t), None) == (None, False) for t in range(0, 1000, 50))
    assert legs.active == 0 and not legs.watches_samples


def test_look_ahead_hands_over_to_the_farthest_waypoint_in_clear_sight():
    from mm_mujoco.guidance.legs import Legs

    raw = chain_config(3, target={"center": [40.0, 5.0], "radius": 0.5},
                       guidance={"mode": "route", "lookahead": 10.0, "spacing": 3.0})  # fmt: skip
    raw["initial"]["ee"] = [5.0, 5.0]
    legs = Legs.of(mm.load_scenario(raw))
    assert legs.hand_over(legs.scenario.initial_state, 0.0)
    dist = np.hypot(*(legs.targets - [5.0, 5.0]).T)
    assert legs.active == np.flatnonzero(dist <= 10.0).max()  # a straight, open route
    assert legs.switch_times == [0.0] * legs.active


def test_look_ahead_never_sees_through_an_obstacle_and_arrives_sooner(guided_run):
    from mm_mujoco.guidance.planner import clearance, min_clearance_along

    run = simulate_ode(wall_scene("route", lookahead=10.0))
    assert run.outcome == "reached" and run.t_final < guided_run.t_final
    clear = clearance(run.scenario, run.scenario.guidance.grid)
    legs, target = leg_index(run), run.extra_arrays["target"]
    for i in np.flatnonzero(np.diff(legs)) + 1:  # the first sample of each new leg
        assert min_clearance_along(clear, np.array([run.state[i, :2], target[i]])) > 0.5


def assert_stretched_legs(run, stretch):
    """Each intermediate leg aimed stretch, /2, /4 or 0 past its waypoint (the longest at least
    once), the final leg at the target, and each hand-over came at the waypoint (within the radius
    or past it). Returns the per-sample target."""
    legs, target = leg_index(run), run.extra_arrays["target"]
    waypoints, radius = run.scenario.guidance.waypoints, run.scenario.guidance.switch_radius
    ran = [j for j in range(legs.max()) if np.any(legs == j)]
    past = np.array([np.hypot(*(target[legs == j][0] - waypoints[j])) for j in ran])
    assert max(past) == pytest.approx(stretch)
    assert np.all(np.isclose(past[:, None], [0.0, stretch / 4, stretch / 2, stretch]).any(axis=1))
    if legs.max() == len(waypoints) - 1:
        assert np.all(target[legs == legs.max()] == run.scenario.target_center)
    for j in ran:
        ee, aim = run.state[np.flatnonzero(legs > j)[0], :2], target[legs == j][0]
        near = np.hypot(*(ee - waypoints[j])) < radius + 0.05
        assert near or np.dot(ee - waypoints[j], aim - waypoints[j]) > -0.05
    return target


def test_a_stretched_leg_aims_past_its_waypoint_keeps_l_monotone_and_arrives_sooner(guided_run):
    """stretch: each intermediate leg's target is a fixed point past its waypoint (on the line
    from where the leg began, in clear sight), so L (recomputed with that target) never rises
    within a leg; the hand-over still measures against the waypoint."""
    run = simulate_ode(wall_scene("route", stretch=6.0))
    assert run.outcome == "reached" and run.t_final < guided_run.t_final
    assert_stretched_legs(run, 6.0)
    assert_lyapunov_recomputed_and_monotone_per_leg(run, recomputed_lyapunov(run))


def test_a_leg_pull_is_the_paper_targets_pull_from_where_the_leg_begins_capped():
    """The first leg's pull is |ee − p| / |ee − aim| at the start, within [1, pull]; the leg's
    scenario carries the drive's δ (of v0) / pull, the other δ as they are; the final leg keeps
    the paper's δ."""
    from mm_mujoco.guidance.legs import Legs

    for most in (1.0, 1.5, 6.0):
        sc = wall_scene("route", pull=most)
        legs = Legs.of(sc)
        ee = sc.initial_state[:2]
        ratio = np.hypot(*(ee - sc.target_center)) / np.hypot(*(ee - legs.target))
        assert ratio > 1.5 and legs.pull == pytest.approx(min(most, ratio), rel=1e-12)
        delta = legs.leg_scenario().delta
        assert delta[0] == sc.delta[0] / legs.pull
        np.testing.assert_array_equal(delta[1:], sc.delta[1:])
        legs.active = len(legs.targets) - 1
        assert legs.leg_scenario() is sc


def assert_pulled_legs(run, most):
    """L̇ = −Σ δ_r ν_r² with each leg's drive δ = gains.delta / its pull (recorded in leg_pulls,
    within [1, pull], > 1 somewhere, 1 on the final leg): the controller ran each leg with it."""
    pulls = np.asarray(run.extra_summary["leg_pulls"])
    legs, sc = leg_index(run), run.scenario
    assert pulls.min() >= 1.0 and pulls.max() <= most and pulls.max() > 1.5
    if run.outcome == "reached":
        assert pulls[-1] == 1.0
    nu = run.state[:, sc.n + 3 :]
    delta = np.tile(sc.delta, (len(legs), 1))
    delta[:, 0] /= pulls[legs]
    expected = -np.sum(delta * nu**2, axis=1)
    np.testing.assert_allclose(run.Ldot, expected, rtol=1e-9, atol=1e-9)


def test_pulled_legs_run_with_their_own_delta_keep_l_monotone_and_arrive_sooner():
    """pull: an intermediate leg's drive δ is divided by its pull, so v0 settles to a faster
    −G_1/δ_1; Theorem 1 holds for any δ > 0, so L never rises within a leg."""
    plain = simulate_ode(wall_scene("route", lookahead=10.0))
    run = simulate_ode(wall_scene("route", lookahead=10.0, pull=6.0))
    assert run.outcome == plain.outcome == "reached"
    assert run.t_final < 0.9 * plain.t_final
    assert_pulled_legs(run, 6.0)
    assert_lyapunov_recomputed_and_monotone_per_leg(run, recomputed_lyapunov(run))


def recomputed_lyapunov(run):
    """L at every sample with its leg's target (δ does not enter L)."""
    from mm_mujoco.lbcs.controller import evaluate

    params = run.scenario.params
    return np.array([evaluate(params._replace(target=p), x).L
                     for p, x in zip(run.extra_arrays["target"], run.state, strict=True)])  # fmt: skip


def test_guided_run_directory_records_the_legs_and_reruns_bit_identically(tmp_path):
    from mm_mujoco import api
    from mm_mujoco.ode import backend as ode
    from mm_mujoco.runs import results

    first = api.execute(wall_scene("route", lookahead=10.0), tmp_path / "run", figures=False)
    back = results.load_run(tmp_path / "run")
    np.testing.assert_array_equal(back.extra_arrays["target"], first.extra_arrays["target"])
    for key in ("legs", "switch_times", "skipped_legs", "route_length", "planning_time_s"):
        assert key in back.extra_summary
    assert back.extra_summary["planning_time_s"] > 0
    rerun = ode.simulate(mm.load_scenario(tmp_path / "run" / "scenario.yaml"))  # no replanning
    np.testing.assert_array_equal(rerun.state, first.state)
    assert rerun.extra_summary["switch_times"] == first.extra_summary["switch_times"]


def test_figures_show_the_route_and_the_leg_switches(guided_run):
    from mm_mujoco.report import plots
    from mm_mujoco.report.guidance import ROUTE_GID, SWITCH_GID

    def gids(fig):
        return [a.get_gid() for ax in fig.axes for a in ax.get_children()]

    workspace = gids(plots.workspace_figure(guided_run))
    assert workspace.count(ROUTE_GID) == 2  # the route line and the waypoint markers
    lyapunov = gids(plots.lyapunov_figure(guided_run))
    switches = np.unique(guided_run.extra_summary["switch_times"]).size
    assert lyapunov.count(SWITCH_GID) == 2 * switches  # on the L and the L̇ panel
    unguided = simulate_ode(mm.load_scenario(overrides=[("sim.t_max", 1.0)]))
    assert ROUTE_GID not in gids(plots.workspace_figure(unguided))
    assert SWITCH_GID not in gids(plots.lyapunov_figure(unguided))


# ---------------------------------------------------------------- guided legs in the MuJoCo backend
@pytest.mark.parametrize("platform", ["ideal", "wheeled"])
def test_mujoco_hands_over_at_the_switch_radius_and_records_the_target(platform):
    from mm_mujoco.sim import backend as mujoco_backend

    scenario = wall_scene("route", t_max=30.0)
    run = mujoco_backend.simulate(scenario, platform)
    switches = run.extra_summary["switch_times"]
    assert run.outcome == "timeout" and len(switches) >= 2
    np.testing.assert_array_equal(run.extra_arrays["target"], scenario.guidance.waypoints[leg_index(run)])
    for j, t_switch in enumerate(switches):
        before = np.flatnonzero(run.t <= t_switch)[-1]  # the last sample of leg j (≤ 0.02 s earlier)
        dist = np.hypot(*(run.state[before, :2] - scenario.guidance.waypoints[j]))
        assert dist < scenario.guidance.switch_radius + 0.1


def test_mujoco_ideal_runs_stretched_legs_like_the_ode():
    from mm_mujoco.sim import backend as mujoco_backend

    run = mujoco_backend.simulate(wall_scene("route", t_max=40.0, stretch=6.0), "ideal")
    assert len(run.extra_summary["switch_times"]) >= 2
    assert_stretched_legs(run, 6.0)


def test_mujoco_ideal_runs_pulled_legs_like_the_ode():
    """The loop's controller takes each leg's δ (ClosedLoop.set_leg): the ideal platform arrives
    as the pulled ODE run does, and sooner than without the pull."""
    from mm_mujoco.sim import backend as mujoco_backend

    plain = mujoco_backend.simulate(wall_scene("route", lookahead=10.0), "ideal")
    ode_run = simulate_ode(wall_scene("route", lookahead=10.0, pull=6.0))
    run = mujoco_backend.simulate(wall_scene("route", lookahead=10.0, pull=6.0), "ideal")
    assert run.outcome == ode_run.outcome == plain.outcome == "reached"
    assert run.extra_summary["leg_pulls"] == pytest.approx(ode_run.extra_summary["leg_pulls"], rel=0.01)
    assert run.t_final == pytest.approx(ode_run.t_final, rel=0.02) and run.t_final < 0.9 * plain.t_final


@pytest.mark.slow
@pytest.mark.parametrize("platform", ["ideal", "wheeled"])
def test_mujoco_guided_run_arrives_like_the_ode(platform, guided_run):
    from mm_mujoco.sim import backend as mujoco_backend

    run = mujoco_backend.simulate(guided_run.scenario, platform)
    assert run.outcome == guided_run.outcome == "reached"
    assert run.extra_summary["legs_completed"] == guided_run.extra_summary["legs_completed"]
    assert run.summary()["max_contacts"] == 0


@pytest.mark.slow
def test_comparison_works_on_a_guided_run(tmp_path):
    """The fidelity comparison of a guided scenario: both backends run the legs, and the
    re-synchronised ODE steers to the active leg's target (so the error stays small)."""
    from mm_mujoco.fidelity import compare

    compare.compare(wall_scene("route", lookahead=10.0), tmp_path, platforms=("ideal",))
    ideal = json.loads((tmp_path / "fidelity.json").read_text())["platforms"]["ideal"]
    assert ideal["outcome"] == {"ode": "reached", "mujoco": "reached", "agree": True}
    assert ideal["resync"]["stats"]["ee"]["median"] < 1e-3  # [m] over 0.5 s, towards the active leg


def test_side_by_side_figure_draws_one_panel_per_run(guided_run):
    from mm_mujoco.report import plots
    from mm_mujoco.report.guidance import ROUTE_GID

    faithful = simulate_ode(wall_scene("none", t_max=5.0))
    fig = plots.side_by_side_figure([faithful, guided_run], ["faithful", "guided"])
    assert len(fig.axes) == 2
    routes = [[a.get_gid() for a in ax.get_children()].count(ROUTE_GID) for ax in fig.axes]
    assert routes == [0, 2]


def test_route_overlay_draws_the_route_and_marks_the_active_waypoint(guided_run):
    from mm_mujoco.render import overlays as render_overlays
    from mm_mujoco.render.route import ACTIVE_RGBA, RouteOverlay
    from mm_mujoco.render.scene import Geom, Polyline
    from mm_mujoco.sim.loop import load_physics

    scenario = guided_run.scenario
    model, _ = load_physics(scenario, "ideal")
    assert any(isinstance(o, RouteOverlay) for o in render_overlays.default_overlays(scenario, model))
    assert not any(isinstance(o, RouteOverlay)
                   for o in render_overlays.default_overlays(wall_scene("none"), model))  # fmt: skip
    samples = render_overlays.Samples(scenario, guided_run.t, np.zeros((guided_run.t.size, 1)),
                                      np.zeros((guided_run.t.size, 3)), None, guided_run.extra_arrays)  # fmt: skip
    overlay = RouteOverlay(scenario)
    i = guided_run.t.size // 2
    geoms = overlay.frame(samples, i).geoms
    assert len(geoms) <= overlay.max_geoms
    assert isinstance(geoms[0], Polyline) and len(geoms[0].points) == len(scenario.guidance.waypoints) + 1
    active = [g for g in geoms if isinstance(g, Geom) and g.rgba == ACTIVE_RGBA]
    assert len(active) == 1
    np.testing.assert_allclose(active[0].pos[:2], guided_run.extra_arrays["target"][i])


def final_legs(final_patience=5.0, final_retries=2, on_stall="skip"):
    """A straight open route whose legs are all handed over but the final one."""
    from mm_mujoco.guidance.legs import Legs

    raw = chain_config(3, target={"center": [40.0, 20.0], "radius": 0.5},
                       guidance={"mode": "route", "final_patience": final_patience,
                                 "final_retries": final_retries, "on_stall": on_stall})  # fmt: skip
    raw["initial"]["ee"] = [20.0, 20.0]
    legs = Legs.of(mm.load_scenario(raw))
    state = legs.scenario.initial_state.copy()
    while not legs.is_final:
        legs.advance(0.0, state)
    return legs, state


def test_a_final_leg_with_no_progress_re_approaches_via_a_detour_then_gives_up():
    legs, state = final_legs()
    target = legs.scenario.target_center
    state[2] = np.pi / 2  # the target abeam of a stopped car
    final = legs.active
    assert legs.step_end(state, 0.0, None) == (None, False)
    assert legs.step_end(state, 5.0, None) == (None, True)  # out of final_patience
    assert not legs.is_final and legs.detours == [final + 1] and legs.final_recoveries == [final]
    assert np.hypot(*(legs.target - state[:2])) == pytest.approx(2.0 * legs.scenario.guidance.switch_radius)
    np.testing.assert_array_equal(legs.targets[-1], target)  # then the target again, as the final leg
    legs.advance(6.0, state)  # the detour point reached
    assert legs.is_final and legs.leg_scenario() is legs.scenario  # the paper's problem again
    assert legs.step_end(state, 6.0, None) == (None, False)
    assert legs.step_end(state, 11.0, None) == (None, True)  # the second and last try
    legs.advance(12.0, state)
    assert len(legs.final_recoveries) == 2
    # no tries left: the final leg goes on under the paper's rules alone
    assert all(legs.step_end(state, float(t), None) == (None, False) for t in range(12, 200, 5))
    assert legs.summary()["final_recoveries"] == legs.final_recoveries


def test_a_stalled_final_leg_re_approaches_and_arrival_stays_the_papers_rule():
    legs, state = final_legs(final_retries=1)
    assert legs.step_end(state, 0.0, Outcome.STALLED) == (None, True)
    legs.advance(1.0, state)
    ending, next_leg = legs.step_end(state, 2.0, Outcome.STALLED)  # no tries left: the run ends
    assert ending.outcome == "stalled" and not next_leg
    reached, _ = legs.step_end(state, 2.0, Outcome.REACHED)
    assert reached.outcome == "reached"  # the final leg's own rule decides arrival


def test_final_recovery_is_off_by_default():
    legs, state = final_legs(final_patience=0.0)
    ending, _ = legs.step_end(state, 0.0, Outcome.STALLED)
    assert ending.outcome == "stalled"
    assert all(legs.step_end(state, float(t), None) == (None, False) for t in range(0, 500, 50))
    assert "final_recoveries" not in legs.summary() and legs.final_recoveries == []
    assert mm.load_scenario().guidance.final_patience == 0.0


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [("guidance.final_patience", -1.0, "guidance.final_patience"),
     ("guidance.final_patience", "soon", "guidance.final_patience"),
     ("guidance.final_patience", 30.0, "guidance.final_patience: only with guidance.mode: route"),
     ("guidance.final_retries", 0, "guidance.final_retries: must be >= 1"),
     ("guidance.final_retries", 1.5, "guidance.final_retries: expected an integer"),
     ("guidance.final_recovery", "pray", "guidance.final_recovery")],
)  # fmt: skip
def test_bad_final_recovery_is_one_line_naming_the_field(key, value, fragment):
    with pytest.raises(ConfigError, match=fragment.replace(".", r"\.")) as err:
        mm.load_scenario(overrides=[(key, value)])
    assert "\n" not in str(err.value)


def test_a_final_leg_can_re_approach_along_a_route_planned_afresh():
    from mm_mujoco.guidance.legs import Legs

    raw = chain_config(3, target={"center": [40.0, 20.0], "radius": 0.5},
                       obstacles={"rods": [{"start": [30.0, 10.0], "end": [30.0, 30.0]}]},
                       guidance={"mode": "route", "final_patience": 5.0, "final_recovery": "replan"})  # fmt: skip
    raw["initial"]["ee"] = [20.0, 20.0]
    legs = Legs.of(mm.load_scenario(raw))
    state = legs.scenario.initial_state.copy()
    while not legs.is_final:
        legs.advance(0.0, state)
    final, before = legs.active, len(legs.targets)
    assert legs.step_end(state, 0.0, Outcome.STALLED) == (None, True)
    planned = legs.targets[final + 1 : -1]
    assert len(planned) >= 2 and legs.active == final + 1 and legs.detours == []
    assert len(legs.targets) == before + len(planned) + 1  # the target again, after the new waypoints
    np.testing.assert_array_equal(legs.targets[-1], legs.scenario.target_center)
    # the new route goes round the rod's end (|y − 20| > 10 somewhere), not through it
    assert np.max(np.abs(planned[:, 1] - 20.0)) > 10.0
