import math

import numpy as np
import pytest
import yaml
from helpers import chain_config

import mm_mujoco as mm
from mm_mujoco.config import load as config
from mm_mujoco.errors import ConfigError, DomainError, PlacementError, UnknownKeyError
from mm_mujoco.lbcs.potentials import avoidance


def test_bundled_paper_scenario_is_table_ii(paper_scenario):
    sc = paper_scenario
    assert sc.n == 3 and sc.ellipse_center.shape == (20, 2) and sc.rod_start.shape == (20, 2)
    np.testing.assert_allclose(
        sc.initial_state, [5, 5, 0, math.pi / 3, -math.pi / 4, -math.pi / 4, 1, 0.05, 0.05, 0.05, 0.05]
    )
    assert sc.phi_max == pytest.approx(7 * math.pi / 18)
    np.testing.assert_array_equal(sc.alpha, np.ones((4, 4)))
    np.testing.assert_array_equal(sc.delta, np.full(5, 500.0))
    assert np.all((sc.ellipse_gamma >= 1) & (sc.ellipse_gamma <= 5))
    assert np.all((sc.rod_sigma > 0) & (sc.rod_sigma <= 1))
    assert np.all((sc.ellipse_axes > 0) & (sc.ellipse_axes <= 3))
    assert np.all(np.abs(sc.rod_end - sc.rod_start) <= 4)


def test_resolved_yaml_round_trips_to_an_equal_scenario(paper_scenario, tmp_path):
    config.save_scenario(paper_scenario, tmp_path / "scenario.yaml")
    text = (tmp_path / "scenario.yaml").read_text()
    assert "random:" not in text
    again = mm.load_scenario(tmp_path / "scenario.yaml")
    assert again == paper_scenario
    np.testing.assert_array_equal(again.ellipse_center, paper_scenario.ellipse_center)
    assert again.random_seed == paper_scenario.random_seed


def test_random_layout_is_seeded_and_keeps_the_start_and_target_clear():
    a = mm.load_scenario(seed=11)
    b = mm.load_scenario(seed=11)
    c = mm.load_scenario(seed=12)
    np.testing.assert_array_equal(a.rod_end, b.rod_end)
    assert not np.array_equal(a.rod_end, c.rod_end)
    values = avoidance(a.params, a.initial_state)
    assert values["EO"].min() > 0 and values["RO"].min() > 0
    # the target stays clear for link n in any pose: end-effector anywhere in the disc, any heading
    rng = np.random.default_rng(0)
    for _ in range(200):
        state = a.initial_state.copy()
        radius, angle = a.target_radius * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        state[:2] = a.target_center + radius * np.array([np.cos(angle), np.sin(angle)])
        state[2], state[3:6] = rng.uniform(-np.pi, np.pi), 0.0  # link n along θ0
        values = avoidance(a.params, state)
        assert values["EO"][-1].min() > 0 and values["RO"][-1].min() > 0


def test_explicit_and_random_obstacles_mix():
    raw = {
        "obstacles": {
            "ellipses": [{"center": [25, 25], "axes": [1, 2], "angle": 0.3, "gamma": [1, 2, 3, 4]}],
            "random": {"seed": 1, "ellipses": 3, "rods": 2},
        }
    }
    sc = mm.load_scenario(raw)
    assert sc.ellipse_center.shape == (4, 2) and sc.rod_start.shape == (2, 2)
    np.testing.assert_array_equal(sc.ellipse_gamma[0], [1, 2, 3, 4])


def test_scalar_gains_expand_to_the_full_lists():
    sc = mm.load_scenario(
        chain_config(2, gains={"alpha": 2.0, "xi": [0.1, 0.2, 0.3], "beta": 1.0, "delta": 100})
    )
    assert sc.alpha.shape == (3, 4) and np.all(sc.alpha == 2.0)
    np.testing.assert_array_equal(sc.xi, [0.1, 0.2, 0.3])
    assert sc.beta.shape == (4,) and sc.delta.shape == (4,)


def _write(tmp_path, text, name="bad.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "raw, error, fragment",
    [
        ({"robot": {"linkz": [1]}}, UnknownKeyError, "did you mean 'links'"),
        ({"gains": {"delta": "fast"}}, ConfigError, "gains.delta"),
        ({"target": {"radius": float("nan")}}, ConfigError, "target.radius: must be finite"),
        ({"workspace": {"width": float("inf")}}, ConfigError, "workspace.width: must be finite"),
        ({"robot": {"links": [0.8, 0.8]}}, ConfigError, "robot.limits.omega_max: expected 2 values"),
        (
            chain_config(2) | {"initial": {"theta": [0, 1.0], "omega": [0, 0, 0]}},
            ConfigError,
            "initial.theta: expected 3 values",
        ),
        ({"robot": {"platform": {"length": 0}}}, ConfigError, "robot.platform.length: must be > 0"),
        ({"robot": {"limits": {"v_max": -1}}}, ConfigError, "robot.limits.v_max: must be > 0"),
        ({"target": {"center": [60, 10]}}, ConfigError, "target.center"),
        (
            {"workspace": {"width": 5, "height": 50}, "target": {"center": [4, 45]}},
            ConfigError,
            "too small for the robot",
        ),
        (
            {"obstacles": {"ellipses": [{"center": [5, 5], "axes": [2, 2], "angle": 0}]}},
            DomainError,
            "overlaps ellipse 0",
        ),
        ({"initial": {"ee": [1.0, 5.0]}}, DomainError, "wall"),
        ({"initial": {"theta": [0, 1.7, -0.7, -0.7]}}, DomainError, "θ1 must lie in"),
        ({"initial": {"theta": [0, 1.0, 0.0, -0.7]}}, DomainError, "θ2 must satisfy"),
        ({"initial": {"v0": 5.0}}, DomainError, "|v0| must be < 5"),
        ({"initial": {"omega": [0, 0, 1.5, 0]}}, DomainError, "|ω2| must be < 1"),
        (
            {
                "obstacles": {
                    "random": {"seed": 0, "ellipses": 3, "rods": 0, "margin": 40.0, "max_attempts": 50}
                }
            },
            PlacementError,
            "could not place",
        ),
        (
            {"obstacles": {"rods": [{"start": [10, 10], "end": [10, 10]}]}},
            ConfigError,
            "start and end coincide",
        ),
        ({"sim": {"method": "Euler"}}, ConfigError, "sim.method"),
        ({"sim": {"max_step_rate": -1}}, ConfigError, "sim.max_step_rate: must be >= 0"),
        ({"robot": {"limits": {"phi_max": 2.0}}}, ConfigError, "phi_max"),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_bad_input_raises_a_typed_error_naming_the_field(raw, error, fragment):
    with pytest.raises(error) as info:
        mm.load_scenario(raw)
    message = str(info.value)
    assert fragment in message and "\n" not in message


def test_missing_file_invalid_yaml_and_object_tags(tmp_path):
    with pytest.raises(ConfigError, match="no such config file"):
        mm.load_scenario(tmp_path / "absent.yaml")
    with pytest.raises(ConfigError, match="invalid YAML at line 3"):
        mm.load_scenario(_write(tmp_path, "robot:\n  links: [1, 2\n"))
    with pytest.raises(ConfigError, match="YAML tag not allowed"):
        mm.load_scenario(_write(tmp_path, "robot: !!python/object/apply:os.system ['echo hi']\n", "tag.yaml"))


def test_overrides_and_seed():
    sc = mm.load_scenario(overrides=[("gains.delta", 100.0), ("obstacles.random.ellipses", 2)], seed=5)
    np.testing.assert_array_equal(sc.delta, np.full(5, 100.0))
    assert sc.ellipse_center.shape == (2, 2) and sc.random_seed == 5
    with pytest.raises(ConfigError, match="no obstacles.random block"):
        mm.load_scenario({}, seed=3)


def test_set_dotted_addresses_list_items():
    raw = {"obstacles": {"ellipses": [{"center": [1, 2]}]}}
    config.set_dotted(raw, "obstacles.ellipses.0.center", [3, 4])
    assert raw["obstacles"]["ellipses"][0]["center"] == [3, 4]
    with pytest.raises(ConfigError, match="no list item 5"):
        config.set_dotted(raw, "obstacles.ellipses.5.center", [0, 0])


def test_scenario_arrays_are_read_only(paper_scenario):
    with pytest.raises(ValueError):
        paper_scenario.initial_state[0] = 1.0
    assert yaml.safe_load(yaml.safe_dump({"a": float(paper_scenario.phi_max)}))["a"] == paper_scenario.phi_max


def test_output_dt_must_be_a_whole_number_of_physics_steps():
    with pytest.raises(ConfigError, match="sim.output_dt: 0.003 must be a whole multiple of mujoco.timestep"):
        mm.load_scenario({"sim": {"output_dt": 0.003}})


def test_every_default_key_is_allowed_and_the_sampling_check_has_one_owner():
    from mm_mujoco.config.load import default_scenario_dict
    from mm_mujoco.scenario import MujocoSettings, SimSettings, steps_per_sample

    assert mm.load_scenario(default_scenario_dict()) == mm.load_scenario({})
    assert steps_per_sample(SimSettings(output_dt=0.02), MujocoSettings(timestep=0.002)) == 10
    with pytest.raises(ConfigError, match="sim.output_dt: 0.003 must be a whole multiple"):
        steps_per_sample(SimSettings(output_dt=0.003), MujocoSettings(timestep=0.002))
