"""The MuJoCo closed loop: state read-out, actuation, outcomes, recording, determinism."""

import copy
import math

import mujoco
import numpy as np
import pytest
from helpers import chain_config

import mm_mujoco as mm
from mm_mujoco.errors import ConfigError
from mm_mujoco.lbcs.kinematics import body_centres, end_effector_from_base
from mm_mujoco.lbcs.potentials import family_minima
from mm_mujoco.sim import backend as mujoco_backend
from mm_mujoco.sim import loop as mujoco_loop
from mm_mujoco.sim import mjcf
from mm_mujoco.sim.backend import ClosedLoop, simulate

OPEN_FIELD = "mm_mujoco/configs/obstacle_free.yaml"


def open_field(**overrides):
    """The Table II robot with no obstacles, started mid-field (room to turn in any direction)."""
    items = [("initial.ee", [25.0, 20.0])] + list(overrides.items())
    return mm.load_scenario(mm.config.bundled_config_path("obstacle_free.yaml"), overrides=items)


def short(scenario_or_raw, t_max: float, **overrides):
    raw = [("sim.t_max", t_max)] + list(overrides.items())
    if isinstance(scenario_or_raw, dict):
        return mm.load_scenario(scenario_or_raw, overrides=raw)
    return mm.load_scenario(mm.config.bundled_config_path(), overrides=raw)


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_initial_keyframe_reads_back_as_the_initial_state(paper_scenario, platform):
    loop = ClosedLoop(paper_scenario, platform)
    np.testing.assert_allclose(loop.read_state(), paper_scenario.initial_state, atol=1e-12)


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_end_effector_site_matches_the_kinematics_of_the_state_read_back(paper_scenario, platform):
    """During 2 s of closed loop: rear axle + Σ ℓk e(φk) of the read θ is the ee site (≤ 1e-6 m).

    The platform points are taken in the arm plane (the wheeled chassis tilts by ~1e-5 rad on
    its tyres, which moves a point 0.5 m lower by ~5e-6 m sideways).
    """
    sc = paper_scenario
    loop = ClosedLoop(sc, platform)
    lift = np.array([0.0, 0.0, sc.mujoco.height - sc.mujoco.wheel_radius])
    for k_stop in (250, 500, 750, 1000):
        while loop.k < k_stop:
            loop.advance(k_stop)
        state = loop.read_state()
        tilt = loop.data.body("chassis").xmat.reshape(3, 3)
        rear = (loop.data.site("rear_axle").xpos + tilt @ lift)[:2]
        ee = end_effector_from_base(rear, state[2 : sc.n + 3], sc.lengths)
        assert np.linalg.norm(ee - loop.data.site("ee").xpos[:2]) <= 1e-6
        centres = body_centres(np.ascontiguousarray(state[: sc.n + 3]), sc.params.lengths)
        centre = (loop.data.body("chassis").xpos + tilt @ lift)[:2]
        assert np.linalg.norm(centres[0] - centre) <= 1e-6


def test_ideal_inverse_dynamics_equals_mj_inverse(paper_scenario):
    loop = ClosedLoop(paper_scenario, "ideal")
    while loop.k < 300:
        loop.advance(300)
    qacc, force = loop.pstate.qacc, loop.pstate.force  # what the kernel just used
    assert not loop.sat.any()
    probe = copy.copy(loop.data)
    probe.qacc[:] = qacc
    mujoco.mj_inverse(loop.model, probe)
    np.testing.assert_allclose(force, probe.qfrc_inverse, rtol=1e-9, atol=1e-9)


def _arm_profile(t: float, n: int) -> np.ndarray:
    """Commanded arm accelerations [rad/s²]: signs chosen to keep θ1 inside ±π/2 and θm ≠ 0."""
    return 0.5 * math.cos(2.0 * t) * np.array([-1.0, 1.0, -1.0])[:n]


def _drive(platform: str, seconds: float, v_of_t, kappa: float):
    """Prescribed u through the actuation (controller bypassed): returns per-step records."""
    sc = open_field()
    n = sc.n
    loop = ClosedLoop(sc, platform)
    h = sc.mujoco.timestep
    rows = []
    for k in range(round(seconds / h)):
        t = k * h
        v, a = v_of_t(t)
        u = np.zeros(n + 2)
        u[0] = a
        u[1] = a * kappa
        u[2:] = _arm_profile(t, n)
        state = loop.step_with(u, (v, v * kappa))
        rows.append((t, v, v * kappa, loop.lateral_slip, *state[n + 3 :], *u[2:]))
    return sc, np.array(rows)


def _ramp_to_4(t: float) -> tuple[float, float]:
    """v_ref [m/s] and its rate: 1 m/s up to 4 m/s at 2 m/s², then held."""
    return (1.0 + 2.0 * t, 2.0) if t < 1.5 else (4.0, 0.0)


@pytest.fixture(scope="module")
def turning_car():
    """The wheeled car driven at 4 m/s on a 5 m radius (κ = 0.2) with the arm moving."""
    return _drive("wheeled", 6.0, _ramp_to_4, 0.2)


def test_wheeled_platform_tracks_commanded_speed_and_yaw_rate(turning_car):
    """Measured after the ramp (t > 3 s): |v0 − v_ref| ≤ 0.5 %, |ω0 − ω_ref| ≤ 2 % of ω_ref."""
    _, r = turning_car
    steady = r[:, 0] > 3.0
    v_err = np.abs(r[steady, 4] - r[steady, 1])
    w_err = np.abs(r[steady, 5] - r[steady, 2])
    assert v_err.max() <= 0.005 * 4.0
    assert w_err.max() <= 0.02 * 0.8
    ramp = (r[:, 0] > 0.3) & (r[:, 0] < 1.5)
    assert np.abs(r[ramp, 4] - r[ramp, 1]).max() <= 0.02  # [m/s] while accelerating


def test_wheeled_lateral_slip_below_one_percent_in_a_5m_turn_at_4mps(turning_car):
    _, r = turning_car
    steady = r[:, 0] > 3.0
    assert np.max(np.abs(r[steady, 3]) / np.abs(r[steady, 4])) < 0.01


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_arm_joints_achieve_a_commanded_acceleration_profile(platform, turning_car):
    """Ideal: every step exactly (inverse dynamics). Wheeled (car turning at 4 m/s): averaged
    over 0.02 s within 0.1 rad/s² of the 0.5 rad/s² profile, no drift over the run."""
    sc, r = turning_car if platform == "wheeled" else _drive("ideal", 3.0, lambda t: (1.0, 0.0), 0.0)
    n, h = sc.n, sc.mujoco.timestep
    omega = r[:, 6 : 6 + n]
    commanded = r[:-1, 6 + n :]
    if platform == "ideal":
        np.testing.assert_allclose(np.diff(omega, axis=0) / h, commanded, atol=1e-8)
        return
    window = 10
    achieved = (omega[window:] - omega[:-window]) / (window * h)
    wanted = np.array([commanded[i : i + window].mean(axis=0) for i in range(len(achieved))])
    settled = r[:-window, 0] > 0.5
    assert np.abs(achieved[settled] - wanted[settled]).max() <= 0.1
    drift = omega[-1] - omega[0] - h * commanded.sum(axis=0)
    assert np.abs(drift).max() <= 1e-3  # [rad/s]


def test_ideal_lateral_slip_below_a_tenth_of_a_percent(paper_scenario):
    run = simulate(short(None, 5.0), "ideal")
    slip, speed = np.abs(run.recording.lateral_slip), np.abs(run.state[:, paper_scenario.n + 3])
    moving = speed > 0.1
    assert moving.sum() > 100
    assert np.max(slip[moving] / speed[moving]) < 1e-3
    assert run.recording.max_slip_ratio < 1e-3  # every step, not only the samples


def test_runs_are_bit_identical():
    sc = short(None, 2.0)
    first, second = simulate(sc, "wheeled"), simulate(sc, "wheeled")
    assert first.outcome == second.outcome
    for name, array in first.arrays().items():
        assert np.array_equal(array, second.arrays()[name]), name


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_recorded_qpos_reproduces_the_recorded_state_and_sample_times(platform):
    """The render contract: mj_forward on recorded (qpos, qvel) gives back the recorded state."""
    sc = short(None, 1.0)
    seen = []
    run = simulate(sc, platform, on_sample=lambda i, t, m, d: seen.append((i, t, d.qpos.copy())))
    assert [i for i, _, _ in seen] == list(range(run.t.size))
    np.testing.assert_array_equal([t for _, t, _ in seen], run.t)
    np.testing.assert_array_equal(np.array([q for _, _, q in seen]), run.recording.qpos)
    np.testing.assert_allclose(run.t, sc.sim.output_dt * np.arange(run.t.size), atol=1e-12)
    loop = ClosedLoop(sc, platform)
    for i in (0, run.t.size // 2, run.t.size - 1):
        loop.data.qpos[:] = run.recording.qpos[i]
        loop.data.qvel[:] = run.recording.qvel[i]
        mujoco.mj_forward(loop.model, loop.data)
        np.testing.assert_allclose(loop.read_state(), run.state[i], atol=1e-12)


def test_summary_reports_the_platform_and_the_physics():
    run = simulate(short(None, 1.0), "wheeled")
    s = run.summary()
    assert run.backend == "mujoco" and run.outcome == "timeout"
    assert s["platform"] == "wheeled"
    assert s["physics_steps"] == round(1.0 / 0.002) + 1
    assert s["real_time_factor"] > 0
    for key in ("saturation_fraction", "max_lateral_slip", "max_slip_ratio", "max_contacts"):
        assert key in s
    n_act = mjcf.compile_model(run.scenario).nu
    assert run.recording.saturated.shape == (run.t.size, n_act)
    assert run.recording.ctrl.shape == (run.t.size, n_act)


def test_a_run_round_trips_through_its_run_directory(tmp_path):
    from mm_mujoco.api import load_run
    from mm_mujoco.runs.results import write_run

    run = simulate(short(None, 0.5), "wheeled")
    write_run(run, tmp_path, figures=False)
    back = load_run(tmp_path)
    assert back.backend == "mujoco" and back.outcome == run.outcome
    assert back.platform == "wheeled"
    for name, array in run.arrays().items():
        np.testing.assert_array_equal(back.arrays()[name], array)


# the public run-directory contract of a wheeled run (README "Outputs"), in the order written
WHEELED_NPZ = ("t", "state", "u", "L", "Ldot", "min_W", "min_EO", "min_RO", "min_S", "min_U", "qpos",
               "qvel", "ctrl", "u_applied", "contacts", "lateral_slip", "saturated", "nu_ref", "steer",
               "state_names", "u_names", "u_applied_names", "nu_ref_names")  # fmt: skip
WHEELED_SUMMARY = ("backend", "outcome", "message", "t_final", "t_end", "final_distance", "min_avoidance",
                   "wall_time_s", "startup_wall_s", "simulation_wall_s", "n_links", "samples", "random_seed",
                   "platform", "timestep",
                   "control_every", "physics_steps", "controller_evaluations_per_step",
                   "real_time_factor", "saturation_fraction", "saturation_by_actuator",
                   "max_lateral_slip", "max_slip_ratio", "max_contacts", "turn_limited_fraction",
                   "provenance")  # fmt: skip


def test_the_recording_is_typed_and_keeps_the_file_names(tmp_path):
    import dataclasses
    import json

    from mm_mujoco.api import load_run
    from mm_mujoco.runs.results import jsonable, write_run
    from mm_mujoco.sim.platforms.wheeled import WheeledRecording

    run = simulate(short(None, 0.2), "wheeled")
    rec = run.recording
    with pytest.raises(dataclasses.FrozenInstanceError):
        rec.platform = "ideal"
    assert isinstance(rec.platform_arrays, WheeledRecording) and "turn_limited_fraction" in rec.platform_summary
    assert list(rec.saturation_by_actuator) == list(rec.actuators)  # one order: the platform's
    write_run(run, tmp_path, figures=False)
    with np.load(tmp_path / "trajectory.npz") as data:
        assert tuple(data.files) == WHEELED_NPZ
    assert tuple(json.loads((tmp_path / "summary.json").read_text())) == WHEELED_SUMMARY
    back = load_run(tmp_path)
    assert back.extra_arrays == {} and back.extra_summary == {}  # all of it in the typed record
    assert back.recording.to_json() == jsonable(rec.to_json())
    np.testing.assert_array_equal(back.recording.platform_arrays.nu_ref, rec.platform_arrays.nu_ref)


@pytest.mark.parametrize("every", [1, 2, 5])
def test_the_controller_runs_every_control_every_steps(every):
    loop = ClosedLoop(short(None, 1.0, **{"mujoco.control_every": every}), "ideal")
    commanded = []
    for k in range(40):
        loop.advance(k)
        commanded.append(loop.u.copy())
    changed = np.any(np.diff(commanded, axis=0) != 0, axis=1)  # at step k + 1
    assert changed.tolist() == [(k + 1) % every == 0 for k in range(39)]


def test_actuator_saturation_is_recorded():
    run = simulate(short(None, 0.2, **{"mujoco.arm_torque_max": 1.0}), "ideal")
    arm = [mjcf.compile_model(run.scenario, "ideal").actuator(f"arm{k}").id for k in (1, 2, 3)]
    assert run.recording.saturation_fraction > 0
    assert run.recording.saturated[:, arm].any()
    assert np.all(np.abs(run.recording.ctrl[:, arm]) <= 1.0)


def test_contact_with_a_wall_is_reported(paper_scenario):
    loop = ClosedLoop(paper_scenario, "ideal")
    x_joint = loop.model.joint("platform_x").qposadr[0]
    loop.data.qpos[x_joint] = -0.05  # the rear axle (and the chassis box's end) past the left wall
    mujoco.mj_forward(loop.model, loop.data)
    assert loop.advance(0) == mujoco_backend.CONTACT
    assert loop.contact_names() == ["chassis_box – wall_left"]


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_a_physical_contact_ends_the_run_as_collision(platform):
    """A chassis corner on the tip of a needle-thin ellipse while every EO > 0.

    The paper's inflated ellipse (A + r, B + r) misses the r-neighbourhood of an elongated
    ellipse near its tips, so this pose is inside D(L) yet in contact.
    """
    heading = math.radians(21.0)
    tip = np.array([28.0, 25.0])  # of the ellipse centred at (25, 25) with axes (3, 0.05)
    centre = tip + 0.975 * np.array([math.cos(math.pi / 4), math.sin(math.pi / 4)])
    rear = centre - 0.9 * np.array([math.cos(heading), math.sin(heading)])
    theta = [heading, 0.3, -0.5, -0.5]
    ee = end_effector_from_base(rear, np.array(theta), np.array([1.8, 0.8, 0.8, 0.8]))
    raw = chain_config(
        3,
        initial={"ee": ee.tolist(), "theta": theta, "v0": 0.0, "omega": [0.0] * 4},
        obstacles={"ellipses": [{"center": [25.0, 25.0], "axes": [3.0, 0.05], "angle": 0.0}]},
    )
    sc = mm.load_scenario(raw, overrides=[("sim.t_max", 1.0)])
    assert family_minima(sc.params, sc.initial_state)[1] > 0  # EO
    run = simulate(sc, platform)
    assert run.outcome == "collision"
    assert run.message.startswith("contact chassis_box – ellipse0 at t = 0.000")
    assert run.recording.contacts[-1] > 0


def test_a_mujoco_warning_ends_the_run_as_diverged(monkeypatch):
    real = mujoco_loop.load_physics

    def poisoned(scenario, platform=None):
        model, data = real(scenario, platform)
        data.qvel[0] = np.nan
        return model, data

    monkeypatch.setattr(mujoco_loop, "load_physics", poisoned)
    run = simulate(short(None, 1.0), "wheeled")
    assert run.outcome == "diverged"
    assert "mjWARN_BADQVEL" in run.message
    np.testing.assert_array_equal(run.state[0], run.scenario.initial_state)


def test_output_dt_must_be_a_multiple_of_the_timestep():
    with pytest.raises(ConfigError, match="sim.output_dt"):
        simulate(short(None, 1.0, **{"sim.output_dt": 0.003}), "wheeled")


def test_written_model_is_self_contained(tmp_path, paper_scenario):
    path = tmp_path / "alone" / "model.xml"
    path.parent.mkdir()
    mujoco_backend.write_model_xml(paper_scenario, path, platform="ideal")
    assert sorted(p.name for p in path.parent.iterdir()) == ["model.xml"]
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nu == paper_scenario.n + 3
    model.camera("overview")


@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_closed_loop_runs_a_second_among_obstacles_without_warnings(cluttered, platform):
    loop = ClosedLoop(cluttered, platform)
    codes = set()
    while loop.k < 500:
        codes.add(loop.advance(500))
    assert loop.warnings() == []
    assert not codes & {mujoco_backend.WARNING, mujoco_backend.NONFINITE, mujoco_backend.CONTACT}


@pytest.mark.slow
@pytest.mark.parametrize("platform", mjcf.PLATFORMS)
def test_paper_scenario_reaches_the_target_without_contact(paper_scenario, platform):
    run = simulate(paper_scenario, platform)
    assert run.outcome == "reached", run.message
    assert run.recording.max_contacts == 0
    assert np.all(run.minima[:, :3] > 0)
