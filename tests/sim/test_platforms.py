"""Platforms: the registry, the objects' interface, no platform branches, the loop's hooks."""

import ast
import inspect

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.errors import ConfigError
from mm_mujoco.sim import kernel as mujoco_kernel
from mm_mujoco.sim import loop as mujoco_loop
from mm_mujoco.sim import mjcf, names, platforms
from mm_mujoco.sim.loop import SAMPLE, ClosedLoop
from mm_mujoco.sim.platforms import PLATFORMS, base, get_platform, platform_names


def test_names_default_first():
    assert platform_names() == ("wheeled", "ideal")
    assert all(PLATFORMS[name].name == name for name in platform_names())


def test_every_platform_describes_itself():
    for platform in PLATFORMS.values():
        assert platform.description and "\n" not in platform.description


def test_get_platform_returns_the_registered_object():
    assert get_platform("ideal") is PLATFORMS["ideal"]


@pytest.mark.parametrize("bad", ["tracked", "", None])
def test_unknown_platform_is_a_config_error_listing_the_names(bad):
    with pytest.raises(ConfigError, match=r"^robot\.base: .* is not one of wheeled, ideal$"):
        get_platform(bad, field="robot.base")
    with pytest.raises(platforms.UnknownPlatformError, match=r"^mujoco\.platform: "):
        get_platform(bad)


# ---------------------------------------------------------------- the platform objects
def test_register_kernels_names_a_missing_hook():
    class Model(tuple):
        pass

    with pytest.raises(TypeError, match="kernels missing: .*record"):
        base.register_kernels(Model, heading=None, control_start=None, reference=None, actuate=None)


@pytest.mark.parametrize("name", platform_names())
def test_every_platform_provides_model_kernels_and_records(paper_scenario, name):
    platform = get_platform(name)
    loop = ClosedLoop(paper_scenario, name, capacity=3)
    assert type(loop.pmodel) in base._HOOKS  # one compiled loop per platform model type
    assert platform.allocate_recording(3)._fields == platform.extra_arrays
    loop.advance(0)
    assert set(loop.arrays()) == {
        "qpos",
        "qvel",
        "ctrl",
        "u_applied",
        "contacts",
        "lateral_slip",
        "saturated",
        *platform.extra_arrays,
    }


@pytest.mark.parametrize("name", platform_names())
def test_the_platform_knows_its_actuators_in_the_compiled_models_order(paper_scenario, name):
    model = mjcf.compile_model(paper_scenario, name)
    compiled = tuple(model.actuator(a).name for a in range(model.nu))
    assert get_platform(name).actuator_names(paper_scenario.n) == compiled


@pytest.mark.parametrize("name", platform_names())
def test_the_names_the_code_reads_exist_in_every_model(paper_scenario, name):
    model = mjcf.compile_model(paper_scenario, name)
    assert model.body(names.CHASSIS) and model.body(names.ENVIRONMENT)
    assert model.geom(names.CHASSIS_BOX) and model.geom(names.TARGET) and model.geom(names.GROUND)
    for site in (names.EE, names.REAR_AXLE, names.ARM_BASE):
        assert model.site(site)
    for sensor in (names.REAR_AXLE_VEL, names.CHASSIS_ANGVEL, names.ROBOT_CONTACTS):
        assert model.sensor(sensor)
    for camera in names.CAMERAS:
        assert model.camera(camera)
    assert model.key(names.INITIAL)
    for k in range(1, paper_scenario.n + 1):
        assert model.body(names.link(k)) and model.joint(names.joint(k))
        assert model.actuator(names.arm_actuator(k))


def _string_constants(module) -> set[str]:
    """String literals of a module's code, docstrings left out."""
    tree = ast.parse(inspect.getsource(module))
    docs = {
        id(node.body[0].value)
        for node in ast.walk(tree)
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef))
        and node.body
        and isinstance(node.body[0], ast.Expr)
    }
    return {
        node.value
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs
    }


@pytest.mark.parametrize("module", [mjcf, mujoco_kernel, mujoco_loop])
def test_builder_and_loop_name_no_platform(module):
    """Platform differences live in the platform objects, not in branches on their names."""
    assert not _string_constants(module) & set(platform_names())


# ---------------------------------------------------------------- hooks for callers of the loop
def test_the_controller_steers_to_the_active_target():
    sc = mm.load_scenario(overrides=[("sim.t_max", 0.1)])
    moved, still = ClosedLoop(sc, "ideal"), ClosedLoop(sc, "ideal")
    moved.target[:] = sc.target_center + [-20.0, 0.0]
    for loop in (moved, still):
        loop.advance(0)
    assert np.array_equal(moved.state, still.state)  # same measurement...
    assert not np.allclose(moved.u, still.u)  # ...another target, another u
    from mm_mujoco.lbcs.controller import _control_kernel

    expected = _control_kernel(moved.state, *moved.params)[0]
    assert np.allclose(moved.u, expected, rtol=1e-3, atol=1e-6)  # the first step's mean u


def test_step_control_applies_an_external_u_for_one_control_period():
    sc = mm.load_scenario(overrides=[("sim.t_max", 0.1), ("mujoco.control_every", 4)])
    loop = ClosedLoop(sc, "ideal")
    n = sc.n
    assert loop.step_control(np.zeros(n + 2)) == SAMPLE
    assert loop.k == 4 and not loop.pending
    # ideal platform, u = 0: inverse dynamics keeps every speed (v0, ω0..ωn)
    np.testing.assert_allclose(loop.state[n + 3 :], sc.initial_state[n + 3 :], atol=1e-6)
    np.testing.assert_array_equal(loop.read_state(), loop.state)  # the state now in mjData
    assert not loop.recording.u_applied[0].any()
    loop.advance(loop.k)  # the controller takes over again
    assert loop.u.any()


def test_the_loop_hands_over_near_the_active_target_only_when_asked():
    sc = mm.load_scenario(overrides=[("sim.t_max", 0.1)])
    loop = ClosedLoop(sc, "ideal")
    loop.status["handover_radius"] = 0.5
    loop.target[:] = loop.read_state()[:2] + [0.3, 0.0]  # the end-effector starts 0.3 m from it
    assert loop.advance(10) == mujoco_loop.HANDOVER and loop.k == 0
    loop.target[:] = sc.target_center  # moved on: the run goes on to the requested step
    assert loop.advance(10) == SAMPLE and loop.k == 10
