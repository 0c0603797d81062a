"""The final leg's re-approach (``guidance.final_recovery: reapproach``): back off, a route to a
run-up point on a clear line in, the staging point, then the paper's final leg again."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import assert_lyapunov_recomputed_and_monotone_per_leg, chain_config

import mm_mujoco as mm
from mm_mujoco.errors import ConfigError
from mm_mujoco.guidance.legs import APPROACH_BEARINGS, Legs, approach_lines
from mm_mujoco.guidance.planner import clearance
from mm_mujoco.outcomes import Outcome

CELL = 0.25  # the bundled planning grid: clearances are read per cell, so exact to a cell or so


def open_scenario(target=(25.0, 25.0), rods=(), **guidance):
    raw = chain_config(
        3,
        target={"center": list(target), "radius": 0.5},
        obstacles={"rods": [{"start": list(s), "end": list(e)} for s, e in rods]},
        guidance={"mode": "route", "final_patience": 5.0, "final_recovery": "reapproach", **guidance},
    )
    raw["initial"]["ee"] = [5.0, 25.0]
    return mm.load_scenario(raw)


def wall_distance(points, workspace):
    return float(np.min(np.minimum(points, workspace - points)))


def test_the_lines_in_are_the_bearings_at_the_standoff_with_their_wall_clearance():
    scenario = open_scenario()
    target, workspace = scenario.target_center, scenario.workspace
    lines = approach_lines(clearance(scenario, CELL), target, 5.7, 3.0, 3.3, workspace)
    assert [line.bearing for line in lines] == list(APPROACH_BEARINGS)  # all inside: scale 1
    for line in lines:
        e = np.array([math.cos(line.bearing), math.sin(line.bearing)])
        np.testing.assert_allclose(line.staging, target + 5.7 * e)
        np.testing.assert_allclose(line.runup, target + 8.7 * e)
        # no obstacle: the least clearance along R → p + 3.3 e is the nearest wall's, at R
        samples = target + np.linspace(3.3, 8.7, 50)[:, None] * e
        assert line.clearance == pytest.approx(wall_distance(samples, workspace), abs=CELL)


def test_a_target_near_a_wall_gets_the_shorter_line_or_none_on_the_wall_side():
    scenario = open_scenario(target=(47.0, 25.0))  # 3 m from the right wall
    by_bearing = {
        round(math.degrees(line.bearing)): line
        for line in approach_lines(
            clearance(scenario, CELL), scenario.target_center, 5.7, 3.0, 3.3, scenario.workspace
        )
    }
    assert 0 not in by_bearing and 15 not in by_bearing  # R at 8.7 m or 0.6 × 8.7 m: past the wall
    np.testing.assert_allclose(by_bearing[180].runup, [47.0 - 8.7, 25.0])  # the open side: full length
    assert 60 in by_bearing  # steep enough to fit at 0.6 × 8.7 m: 47 + 5.22 cos 60° < 50
    np.testing.assert_allclose(
        by_bearing[60].runup, [47.0 + 0.6 * 8.7 * 0.5, 25.0 + 0.6 * 8.7 * math.sqrt(0.75)]
    )


def test_a_rod_across_a_line_in_leaves_it_no_clearance():
    rod = ((20.0, 30.0), (30.0, 30.0))  # across the lines from above, 5 m over the target
    scenario = open_scenario(rods=[rod])
    lines = {
        round(math.degrees(line.bearing)): line
        for line in approach_lines(
            clearance(scenario, CELL), scenario.target_center, 5.7, 3.0, 3.3, scenario.workspace
        )
    }
    assert lines[90].clearance < CELL  # R → S crosses the rod
    # from below: the nearest is the rod, 30 − (25 − 3.3) m from the reach's end of the line
    assert lines[270].clearance == pytest.approx(30.0 - (25.0 - 3.3), abs=CELL)


def stalled_final_leg(theta0=math.pi / 2, **guidance):
    """An open layout, every leg handed over but the final one, the target 5 m abeam of the
    platform (heading θ0 = π/2, the target along +x): a car at rest that G can only ask to yaw."""
    scenario = open_scenario(**guidance)
    legs = Legs.of(scenario)
    state = scenario.initial_state.copy()
    state[2] = theta0
    state[:2] = scenario.target_center - [5.0, 0.0]
    while not legs.is_final:
        legs.advance(0.0, state)
    return legs, state


def test_a_final_leg_out_of_patience_backs_off_then_lines_up_on_a_clear_line_in():
    legs, state = stalled_final_leg()
    final, target = legs.active, legs.scenario.target_center
    standoff, runup, reach = legs.approach_geometry()
    lengths, radius = legs.scenario.lengths, legs.scenario.guidance.switch_radius
    assert (standoff, runup, reach) == pytest.approx(
        (lengths.sum() + radius, 2 * radius, lengths[1:].sum() + lengths[0] / 2)
    )
    assert legs.step_end(state, 0.0, None) == (None, False)
    assert legs.step_end(state, 5.0, None) == (None, True)  # out of final_patience
    assert legs.final_recoveries == [final] and legs.no_progress == [final]
    inserted = legs.targets[final + 1 : -1]
    back, run_up, staging = inserted[0], inserted[-2], inserted[-1]
    # B: the end-effector moved the robot's length straight back along θ0 = π/2
    np.testing.assert_allclose(back, state[:2] - [0.0, lengths.sum()])
    # R and S on one line through the target, S at the standoff, R the run-up further out
    assert math.dist(staging, target) == pytest.approx(standoff)
    assert math.dist(run_up, target) == pytest.approx(standoff + runup)
    np.testing.assert_allclose((run_up - target) / (standoff + runup), (staging - target) / standoff)
    # the route from B ends at R, its waypoints a spacing apart (the last step up to 1.5 spacings)
    steps = np.hypot(*np.diff(inserted[:-1], axis=0).T)
    assert np.all(steps <= 1.5 * legs.scenario.guidance.spacing + 1e-9)
    np.testing.assert_array_equal(legs.targets[-1], target)  # then the target again
    assert legs.reapproach_legs == [final + 1, final + len(inserted) - 1, final + len(inserted)]
    # the re-approach's own legs aim at their points and look no further, though the target is in sight
    assert legs.active == final + 1
    np.testing.assert_array_equal(legs.target, back)
    assert not legs.hand_over(state, 5.0)
    for j in (final + len(inserted) - 1, final + len(inserted)):
        while legs.active < j:
            legs.advance(6.0, state)
        np.testing.assert_array_equal(legs.target, legs.targets[j])
        assert not legs.hand_over(state, 6.0) and legs.active == j
    legs.advance(7.0, state)
    assert legs.is_final and legs.leg_scenario() is legs.scenario  # the paper's problem again
    assert legs.summary()["reapproach_legs"] == legs.reapproach_legs


def test_a_second_re_approach_comes_from_elsewhere_and_arrival_stays_the_papers_rule():
    legs, state = stalled_final_leg()
    assert legs.step_end(state, 0.0, Outcome.STALLED) == (None, True)
    first = legs.targets[-2] - legs.targets[-1]
    while not legs.is_final:
        legs.advance(1.0, state)
    assert legs.step_end(state, 2.0, Outcome.STALLED) == (None, True)
    second = legs.targets[-2] - legs.targets[-1]
    turn = math.acos(float(first @ second) / (np.hypot(*first) * np.hypot(*second)))
    assert turn >= math.radians(45) - 1e-9
    while not legs.is_final:
        legs.advance(3.0, state)
    ending, next_leg = legs.step_end(state, 4.0, Outcome.STALLED)  # final_retries 2: spent
    assert ending.outcome == "stalled" and not next_leg
    reached, _ = legs.step_end(state, 4.0, Outcome.REACHED)
    assert reached.outcome == "reached"  # the final leg's own rule decides arrival


def test_a_back_off_into_an_obstacle_is_shortened_or_dropped():
    lengths = open_scenario().lengths
    # a rod across the platform's way back, 4.5 m behind its centre: backing the robot's length
    # (4.2 m) would bring the centre within r0 of it, 2·switch_radius (3 m) keeps r0 clear
    legs, state = stalled_final_leg()
    centre = legs._starts(state)[1]
    rod = ((centre[0] - 3.0, centre[1] - 4.5), (centre[0] + 3.0, centre[1] - 4.5))
    legs, state = stalled_final_leg(rods=[rod])
    back = legs._back_off(state)
    np.testing.assert_allclose(back, state[:2] - [0.0, 2.0 * legs.scenario.guidance.switch_radius])
    assert 2.0 * legs.scenario.guidance.switch_radius < lengths.sum()
    rod = ((centre[0] - 3.0, centre[1] - 1.5), (centre[0] + 3.0, centre[1] - 1.5))  # right behind it
    legs, state = stalled_final_leg(rods=[rod])
    assert legs._back_off(state) is None


def test_reapproach_is_a_final_recovery_value_and_a_bad_one_is_named():
    assert open_scenario().guidance.final_recovery == "reapproach"
    with pytest.raises(ConfigError, match=r"guidance\.final_recovery: .* detour, replan, reapproach") as err:
        mm.load_scenario(overrides=[("guidance.mode", "route"), ("guidance.final_recovery", "reverse")])
    assert "\n" not in str(err.value)


@pytest.mark.slow
def test_a_final_leg_stall_of_the_guided_batch_is_rescued():
    """Seed 38 of paper_guided.yaml stalls 2.4 m short in the ODE: the platform's front is pinned
    by a rod's end. The re-approach backs it out and brings it in on another line; it arrives by the
    paper's rule (in the disc, at rest), and L never rises within a leg."""
    from mm_mujoco.lbcs.controller import evaluate
    from mm_mujoco.ode import backend as ode

    config = mm.config.load.bundled_config_path("paper_guided.yaml")
    stalled = ode.simulate(mm.load_scenario(config, seed=38))
    assert (
        stalled.outcome == Outcome.STALLED
        and stalled.extra_summary["legs_completed"] == len(stalled.scenario.guidance.waypoints) - 1
    )  # on the final leg
    over = [("guidance.final_patience", 60.0), ("guidance.final_recovery", "reapproach")]
    run = ode.simulate(mm.load_scenario(config, seed=38, overrides=over))
    assert run.outcome == Outcome.REACHED
    assert run.extra_summary["final_recoveries"] and run.extra_summary["reapproach_legs"]
    assert math.dist(run.state[-1, :2], run.scenario.target_center) < run.scenario.target_radius
    params = run.scenario.params
    lyap = np.array(
        [
            evaluate(params._replace(target=p), x).L
            for p, x in zip(run.extra_arrays["target"], run.state, strict=True)
        ]
    )
    assert_lyapunov_recomputed_and_monotone_per_leg(run, lyap)
