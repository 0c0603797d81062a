"""The guidance config block, its registry, and guided legs in the ODE backend."""

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco import config
from mm_mujoco.errors import ConfigError
from mm_mujoco.guidance import MODES, get_mode, mode_names
from mm_mujoco.guidance import planner

from conftest import chain_config


def test_default_is_mode_none_with_no_waypoints(paper_scenario):
    assert paper_scenario.guidance.mode == "none"
    assert paper_scenario.guidance.waypoints.shape == (0, 2)
    np.testing.assert_array_equal(get_mode("none").leg_targets(paper_scenario), [paper_scenario.target_center])


def test_registry_names_every_mode():
    assert mode_names() == ("none", "route") == tuple(MODES)
    with pytest.raises(KeyError, match="guidance.mode"):
        get_mode("zigzag")


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("guidance.mode", "zigzag", "guidance.mode"),
        ("guidance.on_stall", "wait", "guidance.on_stall"),
        ("guidance.grid", 0.0, "guidance.grid"),
        ("guidance.grid", 20.0, "guidance.grid"),
        ("guidance.margin", -1.0, "guidance.margin"),
        ("guidance.spacing", "far", "guidance.spacing"),
        ("guidance.switch_radius", -2, "guidance.switch_radius"),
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
