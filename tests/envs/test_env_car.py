"""The environment with ``robot.model: car``: specs sized and named by the model, and LbcsPolicy
stepping it as ``mm-mujoco run`` runs the car (MuJoCo: bit for bit; ODE: within the zero-order hold)."""

import numpy as np
import pytest
from helpers import chain_config, near_scene

import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.envs.env import MobileManipulatorEnv
from mm_mujoco.envs.policies import LbcsPolicy
from mm_mujoco.envs.stepping import control_interval
from mm_mujoco.errors import ConfigError
from mm_mujoco.outcomes import Outcome
from mm_mujoco.robot_models import get_model

CAR = get_model("car")


@pytest.fixture(scope="module")
def near():
    return near_scene()  # reached in 13.1 s (reversing: the gear goes to −1) on both backends


def episode(env, policy):
    """The states of one episode stepped to its end by ``policy``."""
    step = env.reset()
    states = [step.observation["state"]]
    while not step.last():
        step = env.step(policy(step.observation))
        states.append(step.observation["state"])
    return np.array(states)


def test_specs_have_the_cars_shapes_and_names():
    raw = chain_config(2, sim={"t_max": 0.01})
    raw["robot"]["model"] = "car"
    raw["initial"]["omega"] = [0.05] * 2  # ω1, ω2: the car has no ω0
    sc = mm.load_scenario(raw)
    env = MobileManipulatorEnv(sc, backend="ode")
    n, obs = sc.n, env.reset().observation
    spec = env.observation_spec()
    assert spec["state"].shape == spec["control_state"].shape == (2 * n + 6,)
    assert spec["nu"].shape == (n + 1,) and spec["theta"].shape == (n + 1,)
    assert {k: v.shape for k, v in obs.items()} == {k: s.shape for k, s in spec.items()}
    action = env.action_spec()
    assert action.shape == (n + 1,) and action.name.split() == list(CAR.u_names(n)) == ["u1", "u3", "u4"]
    np.testing.assert_array_equal(action.maximum, np.delete(sc.params.delta * sc.nu_max, 1))
    assert env.state_names == CAR.state_names(n) and env.state_names[-2:] == ("phi", "gear")
    np.testing.assert_array_equal(obs["state"], sc.initial_state)
    np.testing.assert_array_equal(obs["nu"], sc.initial_state[n + 3 : n + 4 + n])
    assert np.isfinite(obs["L"]) and obs["min_S"] > 0
    with pytest.raises(ConfigError, match=r"action: shape \(4,\) is not \(3,\) \(u1, u3, u4\)"):
        env.step(np.zeros(n + 2))
    step = env.step(np.zeros(n + 1))  # it raised in potentials.state_minima
    assert step.mid() and step.observation["state"].shape == (2 * n + 6,)


def test_lbcs_policy_reproduces_the_car_mujoco_run_bit_for_bit(near):
    env = MobileManipulatorEnv(near, backend="mujoco", platform="wheeled")
    states = episode(env, LbcsPolicy(near))
    run = api.simulate(near, "mujoco", platform="wheeled")
    assert env.outcome == run.outcome == Outcome.REACHED and env.message == run.message
    assert env.t_final == run.t[-1] and env.clipped_steps == 0
    assert tuple(run.state_names) == env.state_names
    per_sample = round(near.sim.output_dt / env.control_interval)
    sampled = np.vstack([states[::per_sample], states[-1:]])  # the run records its last instant too
    assert sampled.shape == run.state.shape
    np.testing.assert_array_equal(sampled, run.state)
    assert run.state[:, -1].min() < -0.9  # the gear reversed: φ and σ were really driven


def test_lbcs_policy_follows_the_car_ode_run_within_the_hold_error(near):
    """The ODE run applies u continuously; the environment holds it (and G for φ, σ) over each
    2 ms interval. Measured: end-effector ≤ 1.9 mm apart over the run (0.97 mm at 1 ms: first
    order in the hold), both reached; the run detects the arrival 0.04 s later (13.12 s against
    13.08 s), so the final states differ by 6.7e-4 (the ~1 cm/s the robot still has over it)."""
    env = MobileManipulatorEnv(near, backend="ode")
    states = episode(env, LbcsPolicy(near))
    run = api.simulate(near, "ode")
    assert env.outcome == run.outcome == Outcome.REACHED and env.clipped_steps == 0
    times = control_interval(near) * np.arange(len(states))
    at = np.minimum(np.searchsorted(times, run.t - 1e-9), len(states) - 1)
    assert np.hypot(*(states[at, :2] - run.state[:, :2]).T).max() < 0.005  # [m]
    assert abs(env.t_final - run.t[-1]) < 0.1
    np.testing.assert_allclose(states[-1], run.state[-1], rtol=0, atol=2e-3)
    assert states[:, -1].min() < -0.9 and run.state[:, -1].min() < -0.9  # both reversed


def test_the_proportional_baseline_drives_only_v0_on_the_car_and_omega0_on_the_paper_model():
    from mm_mujoco.envs.policies import ProportionalPolicy

    car = near_scene()
    paper = mm.load_scenario({**chain_config(3, target={"center": [1.0, 8.0], "radius": 0.5})})
    for scenario, nu_size in ((car, 4), (paper, 5)):
        observation = {
            "nu": np.zeros(nu_size),
            "theta": np.zeros(4),
            "ee": np.array([0.0, 0.0]),
            "target": np.array([0.0, 5.0]),
        }
        action = ProportionalPolicy(scenario)(observation)
        assert action.shape == (nu_size,)
        assert abs(action[0]) < 1e-12  # the target is abeam: cos(π/2) = 0, no speed
        if scenario is car:  # ν = (v0, ω1..ω3): the link rates stay damped to 0
            assert np.all(action[1:] == 0.0)
        else:  # ν = (v0, ω0, ω1..ω3): ω0 turns towards the target (heading error +π/2)
            assert action[1] > 0.0 and np.all(action[2:] == 0.0)
