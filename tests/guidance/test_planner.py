"""The route planner: a pure function scenario → waypoints (mm_mujoco.guidance.planner)."""

import math

import numpy as np
import pytest
from helpers import chain_config

import mm_mujoco as mm
from mm_mujoco.guidance import planner
from mm_mujoco.guidance.planner import NoRouteError, plan_route


def room(start=(5.0, 5.0), target=(45.0, 45.0), ellipses=(), rods=(), **guidance):
    raw = chain_config(
        3,
        target={"center": list(target), "radius": 0.5},
        obstacles={"ellipses": list(ellipses), "rods": list(rods)},
    )
    raw["initial"]["ee"] = list(start)
    scenario = mm.load_scenario(raw)
    return scenario, planner.GuidanceSettings(**guidance)


def segment_distance(points, a, b):
    return planner._segment_distance(points[:, 0], points[:, 1], np.asarray(a, float), np.asarray(b, float))


def test_empty_room_gives_the_straight_route_with_evenly_spaced_waypoints():
    scenario, settings = room()
    route = plan_route(scenario, settings)
    straight = math.dist((5, 5), (45, 45))
    assert route.length == pytest.approx(straight, rel=1e-3)
    assert np.max(segment_distance(route.path, (5, 5), (45, 45))) < settings.grid
    np.testing.assert_array_equal(route.waypoints[-1], scenario.target_center)
    gaps = np.hypot(*np.diff(np.vstack([[5, 5], route.waypoints]), axis=0).T)
    np.testing.assert_allclose(gaps[:-1], settings.spacing, rtol=1e-6)
    assert 0.5 * settings.spacing <= gaps[-1] < 1.5 * settings.spacing
    assert len(route.waypoints) == math.floor(straight / settings.spacing - 0.5) + 1


def test_a_wall_of_obstacles_is_passed_through_its_gap_with_clearance():
    # rods along x = 25 from the floor to y = 35: the straight line y = 25 is blocked
    wall = [{"start": [25.0, 0.0], "end": [25.0, 35.0]}]
    scenario, settings = room(start=(5.0, 25.0), target=(45.0, 25.0), rods=wall)
    route = plan_route(scenario, settings)
    crossing = route.path[np.argmin(np.abs(route.path[:, 0] - 25.0))]
    assert crossing[1] > 35.0  # over the top of the wall
    inflation = scenario.radii[0] + settings.margin
    clearance = segment_distance(route.path, (25.0, 0.0), (25.0, 35.0))
    assert clearance.min() >= inflation - settings.grid
    shortest_around = 2 * math.hypot(20.0, 35.0 + inflation - 25.0)  # via the wall's inflated tip
    assert shortest_around - settings.grid < route.length < 1.2 * shortest_around


def test_clearance_cost_keeps_the_route_off_an_obstacle_it_could_graze():
    # one ellipse just below the straight line: the shortest path would graze it
    ellipse = [{"center": [25.0, 22.0], "axes": [3.0, 2.0], "angle": 0.0}]
    scenario, settings = room(start=(5.0, 25.0), target=(45.0, 25.0), ellipses=ellipse)
    route = plan_route(scenario, settings)
    inflation = scenario.radii[0] + settings.margin
    top = 22.0 + 2.0
    assert np.min(route.path[np.abs(route.path[:, 0] - 25.0) < 1.0, 1]) >= top + inflation - settings.grid


def test_no_route_through_a_closed_corridor():
    wall = [{"start": [25.0, 0.0], "end": [25.0, 50.0]}]
    scenario, settings = room(start=(5.0, 25.0), target=(45.0, 25.0), rods=wall)
    with pytest.raises(NoRouteError, match="guidance: no route"):
        plan_route(scenario, settings)
    assert issubclass(NoRouteError, mm.ConfigError)


def test_start_and_target_inside_an_inflation_still_get_a_route():
    # obstacles 1.7 m (start, on the side away from the robot) and 0.5 m (target) from the end
    # points, both inside r0 + margin ≈ 1.87 m
    ellipses = [
        {"center": [7.5, 4.0], "axes": [1.0, 1.0], "angle": 0.0},
        {"center": [45.0, 43.5], "axes": [1.0, 1.0], "angle": 0.0},
    ]
    scenario, settings = room(ellipses=ellipses)
    clear = planner.clearance(scenario, settings.grid)
    inflation = scenario.radii[0] + settings.margin
    for point in (scenario.initial_state[:2], scenario.target_center):
        i, j = planner._cell_of(point, clear.distance.shape, settings.grid)
        assert clear.distance[i, j] < inflation
    route = plan_route(scenario, settings)
    np.testing.assert_array_equal(route.path[0], scenario.initial_state[:2])
    np.testing.assert_array_equal(route.waypoints[-1], scenario.target_center)
    assert route.length < 1.2 * math.dist((5, 5), (45, 45))


def test_cost_is_very_high_inside_the_inflation_and_falls_with_clearance():
    d = np.array([0.1, 1.0, 1.8, 2.0, 4.0, 40.0])
    cost = planner.cell_cost(d, 1.9)
    assert np.all(np.diff(cost) < 0)
    assert cost[2] >= planner.INFLATION_COST > 100 * cost[3]
    assert cost[-1] == pytest.approx(1.0, abs=0.01)


def test_planning_is_deterministic_and_pure(paper_scenario):
    settings = planner.GuidanceSettings(mode="route")
    first = plan_route(paper_scenario, settings)
    second = plan_route(paper_scenario, settings)
    np.testing.assert_array_equal(first.waypoints, second.waypoints)
    np.testing.assert_array_equal(first.path, second.path)
    assert paper_scenario.guidance.waypoints.size == 0  # the scenario is untouched


def test_resample_spacing_and_end():
    path = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 4.0]])
    points = planner.resample(path, 3.0)
    np.testing.assert_allclose(points, [[3, 0], [6, 0], [9, 0], [10, 2], [10, 4]])
    np.testing.assert_allclose(planner.resample(path, 20.0), [[10, 4]])
