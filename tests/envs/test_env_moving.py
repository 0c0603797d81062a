"""The environment with moving obstacles: they advance with the environment's time, the
observations carry them at t, reset puts them back at t = 0, and LbcsPolicy stepped through the
environment follows the ODE run of the same moving scenario."""

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.envs.env import MobileManipulatorEnv
from mm_mujoco.envs.policies import LbcsPolicy
from mm_mujoco.envs.stepping import control_interval
from mm_mujoco.lbcs import motion, potentials
from mm_mujoco.ode import backend as ode

T_MAX = 2.0


def _scenario(velocity, t_max=T_MAX):
    """The paper robot with one ellipse crossing in front of it at ``velocity`` [m/s]."""
    ellipse = {
        "center": [9.0, 7.0],
        "axes": [1.0, 0.6],
        "angle": 0.0,
        "motion": {"type": "linear", "velocity": velocity},
    }
    return mm.load_scenario(
        {"sim": {"t_max": t_max, "output_dt": 0.02}, "obstacles": {"ellipses": [ellipse]}}
    )


def _episode(env, policy, limit=None):
    steps = [env.reset()]
    while not steps[-1].last() and (limit is None or len(steps) <= limit):
        steps.append(env.step(policy(steps[-1].observation)))
    return steps


def _at(scenario, t, x):
    """min EO and L of state x with the obstacles posed at t, computed apart from the env."""
    params = motion.posed_params(scenario.params, motion.scenario_poses(scenario, t))
    return float(np.min(potentials.avoidance(params, x)["EO"])), potentials.lyapunov(params, x).value


@pytest.mark.parametrize("backend", ["ode"])
def test_observations_carry_the_obstacles_at_the_time_of_the_step(backend):
    sc = _scenario([-1.5, -0.5])
    env = MobileManipulatorEnv(sc, backend=backend)
    steps = _episode(env, LbcsPolicy(sc), limit=400)
    for step in steps[::50]:
        obs = step.observation
        eo, lyap = _at(sc, float(obs["time"]), obs["state"])
        assert obs["min_EO"] == pytest.approx(eo, rel=1e-12)
        assert obs["L"] == pytest.approx(lyap, rel=1e-12)
    last = steps[-1].observation
    assert last["time"] == pytest.approx(400 * control_interval(sc))
    fixed_eo, _ = _at(sc, 0.0, last["state"])
    assert abs(float(last["min_EO"]) - fixed_eo) > 0.1  # the obstacle has moved by 1.3 m


def test_reset_puts_the_obstacles_back_at_t_zero():
    sc = _scenario([-1.5, -0.5])
    env = MobileManipulatorEnv(sc, backend="ode")
    policy = LbcsPolicy(sc)
    first = _episode(env, policy, limit=100)
    again = env.reset().observation
    assert again["time"] == 0.0
    for name, value in first[0].observation.items():
        np.testing.assert_array_equal(again[name], value, err_msg=name)
    second = [env.step(policy(again))]
    for name, value in first[1].observation.items():
        np.testing.assert_array_equal(second[0].observation[name], value, err_msg=name)


def test_lbcs_policy_follows_the_ode_run_among_moving_obstacles():
    """The environment holds u over each interval (the zero-order hold of test_env); with the
    obstacle moving, it still follows the ODE run of the moving scenario, and that run is far
    from the one with the obstacle standing still (so reading the obstacles at t matters)."""
    moving, still = _scenario([-1.5, -0.5]), _scenario([0.0, 0.0])
    env = MobileManipulatorEnv(moving, backend="ode")
    steps = _episode(env, LbcsPolicy(moving))
    states = np.array([s.observation["state"] for s in steps])
    times = control_interval(moving) * np.arange(len(states))
    run, fixed = ode.simulate(moving), ode.simulate(still)
    at = np.searchsorted(times, run.t - 1e-9)
    error = np.hypot(*(states[at, :2] - run.state[:, :2]).T).max()
    apart = np.hypot(*(fixed.state[:, :2] - run.state[:, :2]).T).max()
    print(f"end-effector: env vs ODE run {error:.3g} m; moving vs still obstacle {apart:.3g} m")
    assert env.outcome == run.outcome
    assert error < 0.03
    assert apart > 30 * error


def test_the_ode_scene_shows_the_obstacles_where_they_are_at_the_env_time():
    from mm_mujoco.sim.moving import body_name

    sc = _scenario([-1.5, -0.5])
    env = MobileManipulatorEnv(sc, backend="ode")
    policy = LbcsPolicy(sc)
    step = env.reset()
    ellipse = env.physics.model.ptr.body(body_name("ellipse", 0)).id
    for seconds in (0.0, 1.0):
        while env.t < seconds - 1e-9:  # 1 s: the ellipse moves 1.6 m
            step = env.step(policy(step.observation))
        assert env.t == pytest.approx(seconds)
        np.testing.assert_allclose(
            env.physics.data.xpos[ellipse][:2], motion.scenario_poses(sc, env.t).ell_center[0], atol=1e-12
        )
    env.reset()
    np.testing.assert_array_equal(env.physics.data.xpos[ellipse][:2], sc.ellipse_center[0])


@pytest.mark.parametrize("compensation", ["none", "cancel"])
def test_lbcs_policy_reproduces_the_mujoco_run_among_moving_obstacles_bit_for_bit(compensation):
    """Over the MuJoCo loop the policy reads the obstacles as the loop reads its mocap bodies (a
    turning ellipse, a rod on a circle), so the environment is ``mm-mujoco run`` bit for bit."""
    from mm_mujoco import api

    ellipse = {
        "center": [9.0, 7.0],
        "axes": [1.0, 0.6],
        "angle": 0.4,
        "motion": {"type": "linear", "velocity": [-1.5, -0.5], "spin": 0.7},
    }
    rod = {
        "start": [8.0, 2.0],
        "end": [9.0, 3.0],
        "motion": {"type": "circle", "center": [8.0, 4.0], "omega": 0.5},
    }
    obstacles = {"ellipses": [ellipse], "rods": [rod], "compensation": compensation}
    sc = mm.load_scenario({"sim": {"t_max": T_MAX}, "obstacles": obstacles})
    env = MobileManipulatorEnv(sc, backend="mujoco")
    policy = LbcsPolicy(sc)
    step = env.reset()
    states = [step.observation["state"]]
    while not step.last():
        step = env.step(policy(step.observation))
        states.append(step.observation["state"])
    run = api.simulate(sc, "mujoco")
    per_sample = round(sc.sim.output_dt / env.control_interval)
    np.testing.assert_array_equal(np.array(states[::per_sample]), run.state)
    assert env.outcome == run.outcome and env.message == run.message
    posed = motion.posed_params(sc.params, motion.scenario_poses(sc, env.t))
    assert step.observation["L"] == pytest.approx(potentials.lyapunov(posed, step.observation["state"]).value)


def test_the_environment_evades_when_the_guided_run_does():
    """With ``guidance.evade`` the environment's legs look at the moving obstacles as a run's do
    (Legs.replan after each step): a rod coming down on the robot by the wall sends the observed
    target to an evasion point at the ODE run's evasion checks."""
    import dataclasses

    from helpers import wall_scene

    sc = wall_scene(evade=True)
    sc = dataclasses.replace(sc, sim=dataclasses.replace(sc.sim, t_max=3.5))
    run = ode.simulate(sc)
    evaded = [e["t"] for e in run.extra_summary["evasions"]]
    assert len(evaded) >= 2
    env = MobileManipulatorEnv(sc, backend="ode")
    policy = LbcsPolicy(sc)
    step, switches = env.reset(), []
    while not step.last():
        target = step.observation["target"]
        step = env.step(policy(step.observation))
        if not np.array_equal(step.observation["target"], target):
            switches.append(env.t)
    for t in evaded:  # the ODE looks at the first step end past each check, the env at its step
        assert any(abs(s - t) < 0.01 for s in switches), (t, switches)
