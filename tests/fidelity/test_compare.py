"""The fidelity comparison: identities (a run against itself), known offsets and delays, the
derived explanations, the written files, and the ideal MuJoCo platform against the ODE."""

import dataclasses
import json
import math

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.fidelity import compare
from mm_mujoco.lbcs.controller import evaluate
from mm_mujoco.ode import backend as ode
from mm_mujoco.runs.results import write_run
from mm_mujoco.sim.platforms.ideal import IdealRecording
from mm_mujoco.sim.recording import MujocoRecording

OFFSET = np.array([0.0, 0.3])  # [m]
DELAY = 1.0  # [s]


@pytest.fixture(scope="module")
def ode_run():
    """The obstacle-free default scenario: reaches the target (paper-notes)."""
    return ode.simulate(mm.load_scenario({}))


def _fake(run, *, state=None, t=None, extra=None, hold=0):
    """A stand-in 'MuJoCo' run: the ODE run's arrays, delayed by ``hold`` samples at the start
    (the robot held at its initial state), with ``state``/``extra`` replaced."""

    def delay(a):
        return np.concatenate([np.repeat(a[:1], hold, axis=0), a]) if hold else a

    state = delay(run.state if state is None else state)
    dt = run.scenario.sim.output_dt
    t = delay(run.t) + hold * dt if t is None else t
    if hold:
        t[:hold] = dt * np.arange(hold)
    return dataclasses.replace(
        run,
        backend="mujoco",
        t=t,
        state=state,
        u=delay(run.u),
        L=delay(run.L),
        Ldot=delay(run.Ldot),
        minima=delay(run.minima),
        recording=_recording(run, t.size, extra or {}),
    )


def _recording(run, count, arrays):
    """A MuJoCo recording of ``count`` samples: ``arrays`` given, the others zero (nothing happens)."""
    one = {
        "qpos": (1,),
        "qvel": (1,),
        "ctrl": (1,),
        "u_applied": (run.scenario.n + 2,),
        "contacts": (),
        "lateral_slip": (),
        "saturated": (1,),
    }
    values = {name: np.zeros((count, *shape)) for name, shape in one.items()} | arrays
    return MujocoRecording(
        platform="ideal",
        **values,
        platform_arrays=IdealRecording(),
        timestep=0.002,
        control_every=1,
        physics_steps=count,
        controller_evaluations_per_step=1.0,
        real_time_factor=None,
        saturation_fraction=0.0,
        saturation_by_actuator={},
        max_lateral_slip=0.0,
        max_slip_ratio=0.0,
        max_contacts=0,
        platform_summary={},
    )


def test_a_run_against_itself_gives_zero_everywhere(ode_run):
    r = compare.compare_runs(ode_run, ode_run)
    errors = [r[k][m] for k in ("ee_error", "platform_error", "heading_error") for m in ("rms", "max", "end")]
    paths = [r["path"][k][m] for k in ("ee", "platform") for m in ("frechet", "hausdorff")]
    lag = [r["lag"][k] for k in ("median_s", "p90_abs_s", "off_path_median_m", "off_path_max_m")]
    values = errors + paths + lag + list(r["final_position_difference"].values())
    assert values == [0.0] * len(values)
    assert r["outcome"]["agree"] and r["timing"]["arrival_time_ratio"] == 1.0
    assert r["ee_error"]["t_overlap"] == pytest.approx(ode_run.t_final)
    assert r["min_avoidance"] == {
        f: {"ode": v["ode"], "mujoco": v["ode"]} for f, v in r["min_avoidance"].items()
    }
    assert r["lyapunov"]["mujoco"] == r["lyapunov"]["ode"] and r["episodes"] == []
    # re-synchronised: the same model from its own samples, equal to the solver's tolerance
    assert r["resync"]["count"] == compare.RESYNC_COUNT
    assert r["resync"]["stats"]["ee"]["max"] < 1e-5


def test_a_constant_offset_gives_the_offset(ode_run):
    shifted = ode_run.state.copy()
    shifted[:, :2] += OFFSET  # moves the whole robot: every body centre shifts too
    r = compare.compare_runs(ode_run, _fake(ode_run, state=shifted), resync_count=0)
    d = float(np.hypot(*OFFSET))
    assert [r["ee_error"][k] for k in ("rms", "max", "end")] == pytest.approx([d] * 3)
    assert r["path"]["ee"]["frechet"] == pytest.approx(d)
    assert r["path"]["platform"]["frechet"] == pytest.approx(d)
    assert r["final_position_difference"]["platform"] == pytest.approx(d)
    assert r["path"]["ee"]["hausdorff"] <= d + 1e-12
    assert r["heading_error"]["max"] == 0.0


def test_a_delay_is_a_lag_on_the_same_path(ode_run):
    hold = round(DELAY / ode_run.scenario.sim.output_dt)
    r = compare.compare_runs(ode_run, _fake(ode_run, hold=hold), resync_count=0)
    arrival = r["timing"]["arrival_time"]["ode"]
    assert r["timing"]["arrival_time_ratio"] == pytest.approx((arrival + DELAY) / arrival)
    assert r["lag"]["median_s"] == pytest.approx(DELAY, abs=0.02)
    assert r["path"]["ee"]["frechet"] < 1e-9 and r["lag"]["off_path_max_m"] < 1e-9


def test_a_delay_is_explained_as_a_time_lag(ode_run):
    hold = round(DELAY / ode_run.scenario.sim.output_dt)
    r = compare.compare_runs(ode_run, _fake(ode_run, hold=hold), resync_count=0)
    assert r["episodes"], "a 1 s delay at several m/s must make a large deviation"
    assert all(ep["causes"][0]["cause"] == "time lag" for ep in r["episodes"])


def _sideways(scenario):
    """A state at rest in mid-workspace with the target straight to the platform's side: the
    controller asks for a yaw rate at v0 ≈ 0 there (a turn on the spot)."""
    x = scenario.initial_state.copy()
    x[:2] = 25.0
    d = scenario.target_center - x[:2]
    x[2] = math.atan2(d[1], d[0]) + math.pi / 2
    x[scenario.n + 3 :] = 0.0
    return x


def test_commanded_speeds_are_minus_g_over_delta(ode_run):
    sc = ode_run.scenario
    states = ode_run.state[::500]
    expected = [-evaluate(sc.params, x).G[:2] / sc.delta[:2] for x in states]
    np.testing.assert_allclose(compare.commanded_speeds(sc, states), expected, rtol=1e-12)


def _window(run, start, stop, name):
    """A run that leaves the ODE path by 0.5 m on [start, stop) while indicator ``name`` holds."""
    inside = (run.t >= start) & (run.t < stop)
    state = run.state.copy()
    if name == "turn":
        state[inside] = _sideways(run.scenario)
        return _fake(run, state=state)
    state[inside, 1] += 0.5  # across the path, not a delay
    values = {"lateral_slip": 0.3, "saturated": 1.0, "contacts": 2.0}[name]
    return _fake(run, state=state, extra={name: np.where(inside, values, 0.0)})


@pytest.mark.parametrize(
    ("name", "cause"),
    [("turn", "turn limit"), ("lateral_slip", "slip"), ("saturated", "saturation"), ("contacts", "contact")],
)
def test_an_indicator_during_a_deviation_is_named_its_cause(ode_run, name, cause):
    start, stop = 20.0, 30.0
    r = compare.compare_runs(ode_run, _window(ode_run, start, stop, name), resync_count=0)
    (episode,) = r["episodes"]
    assert episode["t_start"] == pytest.approx(start, abs=0.05)
    assert cause in [c["cause"] for c in episode["causes"]]


def test_a_jump_is_located_as_local_model_error_with_its_cause(ode_run):
    t = ode_run.t
    state = ode_run.state.copy()
    state[(t >= 20.0) & (t < 20.3), 1] += 0.5  # the robot jumps away for 0.3 s
    saturated = (t >= 19.0) & (t < 21.0)
    fake = _fake(ode_run, state=state, extra={"saturated": saturated})
    origins = compare.compare_runs(ode_run, fake, resync_count=300)["resync"]["origins"]
    (origin,) = origins
    assert 19.5 <= origin["t_start"] < 20.0 and 20.3 < origin["t_end"] <= 20.8
    assert [c["cause"] for c in origin["causes"]] == ["saturation"]


def test_steering_beyond_fraction_counts_turning_at_standstill(ode_run):
    sc = ode_run.scenario
    states = np.array([_sideways(sc), ode_run.state[-1]])  # a turn on the spot, then at rest
    fake = _fake(ode_run, state=states, t=np.array([0.0, 1.0]))
    fake = dataclasses.replace(fake, u=fake.u[:2], L=fake.L[:2], Ldot=fake.Ldot[:2], minima=fake.minima[:2])
    r = compare.compare_runs(ode_run, fake, resync_count=0)
    assert r["steering_beyond_fraction"]["mujoco"] == pytest.approx(0.5)
    assert r["steering_beyond_fraction"]["ode"] < 0.05


def test_physics_summary_reads_slip_saturation_and_contacts(ode_run):
    t = ode_run.t
    slip = np.where(t < 10.0, 0.4, 0.0)
    extra = {
        "lateral_slip": slip,
        "saturated": np.stack([t < 5.0, t < 1.0], axis=1),
        "contacts": (t > 50.0).astype(int),
    }
    phys = compare.compare_runs(ode_run, _fake(ode_run, extra=extra), resync_count=0)["physics"]
    assert phys["lateral_slip_max"] == 0.4
    assert phys["lateral_slip_rms"] == pytest.approx(0.4 * np.sqrt(10.0 / t[-1]), rel=1e-3)
    assert phys["saturation_fraction"] == pytest.approx(5.0 / t[-1], rel=1e-2)
    assert phys["contact_samples"] == int(np.count_nonzero(t > 50.0))


def test_resync_skips_states_outside_the_domain(ode_run):
    state = ode_run.state.copy()
    state[:, ode_run.scenario.n + 3] = 2 * ode_run.scenario.v_max  # U1 < 0 everywhere
    res = compare.resynchronised_error(_fake(ode_run, state=state), count=5)
    assert res["count"] == 0 and res["skipped_outside_domain"] == 5


def test_comparison_files_can_be_redone_from_the_run_dirs(ode_run, tmp_path):
    fake = _fake(ode_run, hold=25)
    write_run(ode_run, tmp_path / "ode", figures=False)
    write_run(fake, tmp_path / "mujoco_wheeled", figures=False)
    data = compare.recompare(tmp_path, resync_count=3)
    stored = json.loads((tmp_path / "fidelity.json").read_text())
    direct = compare.compare_runs(ode_run, fake, resync_count=3)
    assert stored["platforms"]["wheeled"]["ee_error"] == pytest.approx(direct["ee_error"])
    assert data["platforms"]["wheeled"]["timing"] == direct["timing"]
    assert "## wheeled: where and why" in (tmp_path / "fidelity.md").read_text()
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == sorted(compare.FIGURES)


def test_unknown_platform_is_a_config_error(tmp_path):
    with pytest.raises(mm.ConfigError, match="platform: 'tracked'"):
        compare.compare(mm.load_scenario({}), tmp_path, platforms=("wheeled", "tracked"))


IDEAL_FRECHET_BOUND = 0.03  # [m] ideal MuJoCo platform against the ODE, no obstacles
IDEAL_ARRIVAL_BOUND = 0.01  # relative arrival-time difference


@pytest.mark.slow
def test_ideal_platform_agrees_with_the_ode_without_obstacles(ode_run):
    from mm_mujoco.sim.backend import simulate

    mj_run = simulate(ode_run.scenario, platform="ideal")
    r = compare.compare_runs(ode_run, mj_run, resync_count=10)
    assert r["outcome"] == {"ode": "reached", "mujoco": "reached", "agree": True}
    assert r["path"]["ee"]["frechet"] <= IDEAL_FRECHET_BOUND
    assert abs(r["timing"]["arrival_time_ratio"] - 1.0) <= IDEAL_ARRIVAL_BOUND


def test_the_result_is_typed_and_its_verdicts_reach_the_json(ode_run):
    from mm_mujoco.fidelity import measure as fidelity

    hold = round(DELAY / ode_run.scenario.sim.output_dt)
    result = fidelity.measure(ode_run, _fake(ode_run, hold=hold), resync_count=0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.episode_count = 0
    assert result.judgement.space_time == "time_lag"  # the same path, one second late
    assert result.judgement.cause_tally[0].cause == "time lag"
    data = result.to_json()
    assert data["judgement"]["space_time"] == "time_lag" and "series" not in data
    assert data["episodes"][0]["causes"][0]["cause"] == "time lag"
    same = fidelity.measure(ode_run, ode_run, resync_count=0).judgement
    assert (same.space_time, same.accumulated, same.carried_over) == ("agree", False, ())


@pytest.fixture(scope="module")
def moving_scenario():
    """The bundled moving-obstacle scenario, its first 12 s."""
    config = mm.config.bundled_config_path("moving_obstacles.yaml")
    return mm.load_scenario(config, overrides=[("sim.t_max", 12.0)])


def test_resync_propagates_with_the_obstacles_where_they_are_then():
    """``propagate`` from a sample's time follows the ODE's own run (unguided: one target, one δ)."""
    config = mm.config.bundled_config_path("moving_obstacles.yaml")
    sc = mm.load_scenario(config, overrides=[("sim.t_max", 7.0), ("guidance.mode", "none")])
    run = ode.simulate(sc)
    horizon = 2.0
    i = np.searchsorted(run.t, 4.0)
    j = i + round(horizon / sc.sim.output_dt)
    assert run.t[j] == pytest.approx(run.t[i] + horizon)
    at_t = ode.propagate(sc, run.state[i], horizon, t0=float(run.t[i]))
    at_0 = ode.propagate(sc, run.state[i], horizon)  # the schedule from t = 0
    assert np.max(np.abs(at_t - run.state[j])) < 1e-4
    assert np.max(np.abs(at_0 - run.state[j])) > 10 * np.max(np.abs(at_t - run.state[j]))


def test_compare_runs_on_a_moving_obstacle_scenario(moving_scenario, tmp_path):
    data = compare.compare(moving_scenario, tmp_path / "cmp", platforms=("ideal", "wheeled"), resync_count=4)
    for platform in ("ideal", "wheeled"):
        r = data["platforms"][platform]
        assert r["outcome"] == {"ode": "timeout", "mujoco": "timeout", "agree": True}
        assert math.isfinite(r["path"]["ee"]["frechet"]) and r["resync"]["count"] > 0
    # the ideal platform follows the ODE among the moving obstacles (measured: 0.011 m)
    assert data["platforms"]["ideal"]["path"]["ee"]["frechet"] <= IDEAL_FRECHET_BOUND
    run = mm.load_run(tmp_path / "cmp" / "mujoco_wheeled")
    assert run.extra_arrays["mocap_pos"].shape[1] == 12 and "dLdt_obstacles" in run.extra_arrays
