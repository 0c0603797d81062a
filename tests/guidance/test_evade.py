"""Evasion of moving obstacles (``guidance.evade``): the predicted contact against its closed form,
the evasion point clear of the fixed obstacles and out of the moving one's swept band, the config
key's validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.errors import ConfigError
from mm_mujoco.guidance import evade
from mm_mujoco.guidance.legs import Legs
from mm_mujoco.guidance.planner import clearance, min_clearance_along
from mm_mujoco.lbcs.kinematics import body_centres

RADIUS, SPEED, HORIZON, MARGIN = 1.0, 0.5, 8.0, 0.5


def scene(offset=(7.0, 0.4), velocity=(-SPEED, 0.0), rods=(), evade_block=None, v0=0.0, ee=(15.0, 15.0)):
    """The robot at rest (ν = 0 but v0) at ``ee``, heading +x, and a circular ellipse of radius
    :data:`RADIUS` at the platform centre + ``offset`` moving at ``velocity``."""
    raw = {
        "initial": {"ee": list(ee), "v0": v0, "omega": [0.0, 0.0, 0.0, 0.0]},
        "target": {"center": [40.0, 15.0] if ee[0] < 30.0 else [10.0, 40.0], "radius": 0.5},
        "guidance": {"mode": "route", **({} if evade_block is None else {"evade": evade_block})},
    }
    base = mm.load_scenario({**raw, "guidance": {"mode": "none"}})
    centre = platform(base)
    raw["obstacles"] = {
        "ellipses": [
            {
                "center": (centre + np.asarray(offset)).tolist(),
                "axes": [RADIUS, RADIUS],
                "angle": 0.0,
                "motion": {"type": "linear", "velocity": list(velocity)},
            }
        ],
        "rods": [{"start": list(s), "end": list(e)} for s, e in rods],
    }
    return mm.load_scenario(raw)


def platform(scenario):
    q = np.ascontiguousarray(scenario.initial_state[: scenario.n + 3])
    return body_centres(q, scenario.params.lengths)[0]


def contact_time(scenario, margin):
    """The closed form: the first τ with |p_m − c(τ)| = R + r_m + margin over the discs
    (c(τ) = c0 + vτ, the discs at rest; the ellipse a circle, so the clearance is exact)."""
    q = np.ascontiguousarray(scenario.initial_state[: scenario.n + 3])
    discs = body_centres(q, scenario.params.lengths)
    c0 = scenario.ellipse_center[0]
    v = np.asarray(scenario.ellipse_motion[0].velocity)
    times = []
    for p, r in zip(discs, scenario.params.radii, strict=True):
        d = c0 - p  # |d + vτ|² = s²
        s = RADIUS + r + margin
        a, b, c = v @ v, 2 * d @ v, d @ d - s * s
        disc = b * b - 4 * a * c
        if disc >= 0:
            root = (-b - math.sqrt(disc)) / (2 * a)
            if root >= 0:
                times.append(root)
    return min(times)


@pytest.mark.parametrize("offset", [(7.0, 0.0), (7.0, 0.4), (6.0, -0.8)])
def test_the_time_to_contact_is_the_closed_form(offset):
    scenario = scene(offset=offset)
    found = evade.threat(scenario, scenario.initial_state, 0.0, HORIZON, MARGIN)
    assert found is not None and found.label == "ellipse 0"
    # linear between samples 0.25 s apart (|d(τ)| is nearly linear there): within a few ms
    assert found.time == pytest.approx(contact_time(scenario, MARGIN), abs=5e-3)
    # the least clearance over the samples, from the closed form at the same times
    q = np.ascontiguousarray(scenario.initial_state[: scenario.n + 3])
    discs = body_centres(q, scenario.params.lengths)
    taus = np.arange(0.0, HORIZON + 1e-9, evade.SAMPLE_S)
    centres = scenario.ellipse_center[0] + taus[:, None] * np.array([-SPEED, 0.0])
    gaps = np.linalg.norm(centres[:, None] - discs[None], axis=-1) - RADIUS - scenario.params.radii
    assert found.clearance == pytest.approx(gaps.min(), abs=1e-9)
    assert found.body == int(np.argmin(gaps[np.argmin(gaps.min(axis=1))]))


def test_an_obstacle_moving_away_or_too_far_is_no_threat():
    away = scene(velocity=(SPEED, 0.0))
    assert evade.threat(away, away.initial_state, 0.0, HORIZON, MARGIN) is None
    far = scene(offset=(7.0 + SPEED * HORIZON + 2.0, 0.0))
    assert evade.threat(far, far.initial_state, 0.0, HORIZON, MARGIN) is None


def test_a_moving_robot_is_carried_along_at_its_velocity():
    # the robot drives at 1 m/s towards the obstacle: the contact comes sooner than at rest
    still, driving = scene(), scene(v0=1.0)
    t_still = evade.threat(still, still.initial_state, 0.0, HORIZON, MARGIN).time
    t_driving = evade.threat(driving, driving.initial_state, 0.0, HORIZON, MARGIN).time
    assert t_driving < t_still - 1.0


def swept_band_gap(scenario, point, radius):
    """Distance of a disc (centre ``point``, ``radius``) to the band the obstacle sweeps over the
    horizon (its centre's segment, grown by its radius)."""
    c0 = scenario.ellipse_center[0]
    c1 = c0 + HORIZON * np.asarray(scenario.ellipse_motion[0].velocity)
    seg = c1 - c0
    lam = np.clip((point - c0) @ seg / (seg @ seg), 0.0, 1.0)
    return float(np.linalg.norm(point - c0 - lam * seg)) - RADIUS - radius


@pytest.mark.parametrize("rods", [(), (((16.5, 10.0), (16.5, 20.0)),)])
def test_the_evasion_point_is_clear_and_out_of_the_swept_band(rods):
    # an obstacle coming at the robot's side (from above, +y): the robot drives away along one of
    # the candidate bearings; with a fixed rod across the way ahead it backs away instead
    scenario = scene(offset=(0.0, 5.0), velocity=(0.0, -SPEED), rods=rods)
    grid = clearance(scenario, scenario.guidance.grid)
    state = scenario.initial_state
    reach = scenario.guidance.switch_radius
    found = evade.evasion_point(scenario, grid, state, 0.0, HORIZON, reach)
    assert found is not None
    aim, kept, stay = found
    assert kept >= stay + evade.GAIN and stay < 0.0  # staying is hit; the evasion is clear of it
    ee, centre = state[:2], platform(scenario)
    direction = (aim - ee) / np.linalg.norm(aim - ee)
    distance = np.linalg.norm(aim - ee) - reach
    heading = np.array([math.cos(state[2]), math.sin(state[2])])
    turned = math.atan2(heading[0] * direction[1] - heading[1] * direction[0], direction @ heading)
    assert min(abs(math.remainder(turned - b, math.tau)) for b in evade.BEARINGS) < 1e-9  # a candidate's
    moved = centre + distance * direction
    for start, end, need in ((centre, moved, scenario.params.radii[0]), (ee, aim, scenario.params.radii[-1])):
        assert min_clearance_along(grid, np.array([start, end])) >= need  # walls, fixed rod
        assert np.all(end > 0) and np.all(end < scenario.workspace)
    assert swept_band_gap(scenario, moved, scenario.params.radii[0]) > 0.0
    if rods:  # the rod is along x = 16.5: not driven through
        assert aim[0] < 16.5 and moved[0] < centre[0]


def nose_in(**more):
    """The robot nose-in at the right wall (its end-effector 0.8 m from it) with a fixed rod across
    the way back 1.4 m behind the platform centre, and the circle coming at it from behind."""
    at = (49.2, 25.0)
    base = scene(ee=at)
    back = float(platform(base)[0]) - 1.4
    return scene(
        ee=at, offset=(-6.0, 0.0), velocity=(SPEED, 0.0), rods=(((back, 20.0), (back, 30.0)),), **more
    )


def test_pinned_nose_in_at_a_wall_the_escape_runs_along_it():
    # ahead is the wall, behind the rod: every candidate of the straight ±60° lines ahead or back
    # is out or too close; the search still has candidates, across the heading, and the best one
    # leaves the obstacle's swept band
    scenario = nose_in()
    grid = clearance(scenario, scenario.guidance.grid)
    state = scenario.initial_state
    found = evade.candidates(scenario, grid, state, 0.0)
    assert found
    heading = np.array([math.cos(state[2]), math.sin(state[2])])
    for option in found:
        along = abs(option.move @ heading) / np.linalg.norm(option.move)
        assert along < math.cos(math.radians(60)), math.degrees(option.bearing)
        assert np.all(option.aim > 0) and np.all(option.aim < scenario.workspace)
    chosen = evade.evasion_point(scenario, grid, state, 0.0, HORIZON, 0.0)
    assert chosen is not None
    aim, kept, stay = chosen
    assert stay < 0.0 and kept >= stay + evade.GAIN
    assert abs(aim[1] - state[1]) > 2.0 * abs(aim[0] - state[0])  # along the wall (x), not off it
    moved = platform(scenario) + (aim - state[:2])
    assert swept_band_gap(scenario, moved, scenario.params.radii[0]) > 0.0


@pytest.mark.parametrize(("fraction", "expected"), [(0.0, 8.0), (0.5, 8.0), (0.75, 4.5), (0.95, 1.7)])
def test_an_evasion_leg_begun_near_its_speed_bounds_keeps_the_papers_damping(fraction, expected):
    # the divisor of δ: the full pull up to half the bound, then linearly down to 1 at the bound
    scenario = scene(v0=fraction * 5.0, evade_block={})
    assert scenario.nu_max[0] == 5.0
    assert evade.leg_pull(scenario, scenario.initial_state, 8.0) == pytest.approx(expected)


def test_the_leg_takes_the_speed_aware_pull():
    # an evasion begun while driving at 90 % of v_max gets δ/1.7 ... δ/2.4, not δ/8; at rest δ/8
    for v0, ahead, most in ((4.5, 12.0, 2.4), (0.0, 7.0, 8.0)):
        scenario = scene(offset=(ahead, 0.4), evade_block={}, v0=v0)  # head on
        legs = Legs.of(scenario)
        assert legs.evade(0.0, scenario.initial_state)
        assert legs.active in legs.evade_legs
        assert legs.pull == pytest.approx(evade.leg_pull(scenario, scenario.initial_state, 8.0))
        assert 1.0 < legs.pull <= most
        assert legs.leg_scenario().delta[0] == pytest.approx(scenario.delta[0] / legs.pull)


def test_no_threat_where_it_passes_clear():
    scenario = scene(offset=(7.0, 6.0))  # passes 6 m to the side
    assert evade.threat(scenario, scenario.initial_state, 0.0, HORIZON, MARGIN) is None


def test_the_config_key_is_validated_and_recorded():
    scenario = scene(evade_block={"horizon": 6.0})
    assert scenario.guidance.evade == mm.scenario.EvadeSettings(horizon=6.0)
    again = mm.load_scenario(mm.scenario.scenario_to_dict(scenario))
    assert again.guidance.evade == scenario.guidance.evade
    assert "evade" not in mm.scenario.scenario_to_dict(scene())["guidance"]  # written only when set
    for block, key in (
        ({"horizon": 0.0}, "guidance.evade.horizon"),
        ({"horizon": 61.0}, "guidance.evade.horizon"),
        ({"clearance": -1.0}, "guidance.evade.clearance"),
        ({"pull": 0.5}, "guidance.evade.pull"),
        ({"every": 9.0}, "guidance.evade.every"),
        ({"speed": 1.0}, "guidance.evade"),
        (3.0, "guidance.evade"),
    ):
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as info:
            scene(evade_block=block)
        assert "\n" not in str(info.value)
    with pytest.raises(ConfigError, match="guidance.evade: only with guidance.mode: route"):
        mm.load_scenario({"guidance": {"mode": "none", "evade": {}}})


@pytest.mark.parametrize("at_point", [True, False])
def test_an_evasion_leg_does_not_wait_at_its_point(at_point):
    # the obstacle crosses the way on ahead (no threat to the robot where it stands, the way on
    # blocked): a leg still short of its point waits; one at its point (F → 0, and with it the
    # barrier terms F·Φ of L) hands over, to a new evasion point or back to the route
    scenario = scene(offset=(7.2, 3.5), velocity=(0.0, -SPEED), evade_block={})
    state = scenario.initial_state
    settings = scenario.guidance.evade
    assert evade.threat(scenario, state, 0.0, settings.horizon, settings.clearance) is None
    legs = Legs.of(scenario)
    on = legs.targets[0]
    assert evade.resume_threat(scenario, state, 0.0, settings.horizon, settings.clearance, on) is not None
    point = state[:2] + (0.0 if at_point else 3.0) * np.array([-1.0, 0.0])
    legs._insert_legs(point[None])
    legs.evade_legs.append(legs.active + 1)
    legs.advance(0.0, state)
    leg = legs.active
    assert legs.evade(0.5, state) is at_point
    assert (legs.active != leg) is at_point
