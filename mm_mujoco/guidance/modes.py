"""The two guidance modes: ``none`` (the paper's controller, one leg) and ``route`` (legs along a
planned route, :mod:`mm_mujoco.guidance.planner`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from mm_mujoco.guidance.base import GuidanceMode
from mm_mujoco.guidance.planner import check_size, grid_cells, plan_route
from mm_mujoco.scenario import GuidanceSettings, Scenario


class NoGuidance(GuidanceMode):
    """The faithful controller: one leg to the paper's target."""

    name = "none"

    def plan(self, scenario: Scenario) -> GuidanceSettings:
        return scenario.guidance

    def leg_targets(self, scenario: Scenario) -> np.ndarray:
        return np.asarray(scenario.target_center, dtype=float).reshape(1, 2)


class RouteGuidance(GuidanceMode):
    """A clearance-aware route; its waypoints are the legs' targets (planned once, then recorded)."""

    name = "route"

    def check(self, scenario: Scenario) -> None:
        settings = scenario.guidance
        if settings.waypoints.size:  # recorded: no plan, but the legs' clearance uses the grid
            grid_cells(scenario.workspace, settings.grid)
        else:
            check_size(scenario, settings)

    def plan(self, scenario: Scenario) -> GuidanceSettings:
        settings = scenario.guidance
        if settings.waypoints.size:
            return settings  # recorded in the resolved scenario: a rerun does not replan
        route = plan_route(scenario, settings)
        return dataclasses.replace(settings, waypoints=route.waypoints, planning_time_s=route.planning_time_s)

    def leg_targets(self, scenario: Scenario) -> np.ndarray:
        return np.asarray(scenario.guidance.waypoints, dtype=float)
