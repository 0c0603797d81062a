"""The wheeled platform keeps the measured speeds within the paper's bounds (v_max, ωk_max) when
commanded at them: the drive's governors (axle speed, rim speed), the arm servos' governor and the
drive reference kept within the drive's reach of the measured speed."""

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.sim.loop import ClosedLoop
from mm_mujoco.sim.platforms import wheeled

AT_BOUND = 1.0 - 1e-4  # the reference a speed at its barrier has (|ν_ref| < ν_max)


def open_field():
    """The Table II robot with no obstacles, headed along +x with 40 m of room ahead."""
    items = [("initial.ee", [5.0, 25.0])]
    return mm.load_scenario(mm.config.bundled_config_path("obstacle_free.yaml"), overrides=items)


def _commanded_at_the_bound(loop: ClosedLoop, seconds: float, arm_rate: float = 0.0) -> np.ndarray:
    """v_ref at AT_BOUND·v_max straight ahead (u = 0, arm references at ``arm_rate``) for
    ``seconds``; rows (v0, ω1..ωn, the rear wheels' axle-equivalent rim speeds)."""
    sc, pm, data = loop.scenario, loop.pmodel, loop.data
    n = sc.n
    rows = []
    for _ in range(round(seconds / sc.mujoco.timestep)):
        loop.pstate.arm_ref[:] = arm_rate
        state = loop.step_with(np.zeros(n + 2), (AT_BOUND * sc.v_max, 0.0))
        turn = 0.5 * pm.track * data.sensordata[loop.layout.angvel + 2]
        rims = [
            pm.wheel_radius * data.qvel[pm.spin_left] + turn,
            pm.wheel_radius * data.qvel[pm.spin_right] - turn,
        ]
        rows.append((state[n + 3], *state[n + 5 :], *rims))
    return np.array(rows)


def test_the_drive_commanded_at_v_max_stays_under_it_with_a_push_from_behind():
    """A steady 100 N push along the heading: the speed loop alone (error τ F/m_eff ≈ 0.08 m/s)
    would carry v0 past v_max; the axle-speed governor brakes at the cap."""
    sc = open_field()
    loop = ClosedLoop(sc, "wheeled")
    chassis = loop.model.body("chassis").id
    loop.data.xfrc_applied[chassis, 0] = 100.0  # [N] the heading is +x
    rows = _commanded_at_the_bound(loop, 4.0)
    v0 = rows[:, 0]
    assert v0.max() < sc.v_max
    assert v0[-500:].min() > 0.96 * sc.v_max  # it did drive at the bound


def test_a_lifted_rear_wheel_cannot_spin_past_the_speed_bound():
    """Without gravity the car floats: the drive's torque only spins the wheels, whose rim speed
    (the speed they give the car when they land) the rim-speed governor holds at the cap."""
    sc = open_field()
    loop = ClosedLoop(sc, "wheeled")
    loop.model.opt.gravity[:] = 0.0
    loop.data.qpos[2] += 0.05  # [m] the wheels off the ground
    rows = _commanded_at_the_bound(loop, 1.0)
    rims = rows[:, -2:]
    assert loop.data.ncon == 0  # no ground contact
    assert rims.max() < loop.pmodel.speed_cap + 1e-3 < sc.v_max
    assert rims[-1].min() > 0.99 * loop.pmodel.speed_cap  # driven to the cap


def test_an_arm_joint_commanded_at_its_bound_stays_under_it_against_a_disturbance():
    """A 200 N m torque on joint 1 along its motion: the servo alone would run τ/kv = 0.01 rad/s
    past ω1_max; its governor holds the command where the measured rate is at the cap."""
    sc = open_field()
    loop = ClosedLoop(sc, "wheeled")
    dof = loop.layout.arm_dof[0]
    loop.data.qfrc_applied[dof] = -200.0
    omega_max = sc.omega_max[0]
    rows = _commanded_at_the_bound(loop, 0.5, arm_rate=-AT_BOUND * omega_max)
    omega1 = rows[50:, 1]  # after the servo's first steps
    assert np.abs(omega1).max() < omega_max
    assert np.abs(omega1).min() > 0.95 * omega_max


def test_the_governors_leave_a_command_inside_the_bounds_alone():
    cap, gain = 4.95, 100.0
    assert wheeled._governed(gain, cap, 12.5, 4.0) == 12.5
    assert wheeled._governed(gain, cap, -12.5, -4.0) == -12.5
    assert wheeled._governed(gain, cap, 12.5, cap) == 0.0  # at the cap: no push
    assert wheeled._governed(gain, cap, 0.0, cap + 0.01) == pytest.approx(-1.0)  # past it: a brake
    assert wheeled._governed(gain, cap, 12.5, -cap - 0.01) == 12.5  # pushing back inside
    assert wheeled._servo_governed(0.5, 0.01, 0.99) == 0.5
    assert wheeled._servo_governed(0.985, 0.01, 0.99) == pytest.approx(0.98)
    assert wheeled._servo_governed(-0.985, -0.01, 0.99) == pytest.approx(-0.98)


def test_the_drive_reference_stays_within_the_drives_reach_of_the_measured_speed():
    """The stiff start of a Table II run asks for far more acceleration than the traction-limited
    drive has: v_ref waits within its reach of v0 (no wind-up)."""
    sc = mm.load_scenario(overrides=[("sim.t_max", 1.0)])
    run = mm.api.simulate(sc, "mujoco", platform="wheeled")
    v0 = run.state[:, sc.n + 3]
    gap = np.abs(run.recording.platform_arrays.nu_ref[:, 0] - v0)
    reach = ClosedLoop(sc, "wheeled").pmodel.speed_reach
    assert gap.max() <= reach + 1e-9
    assert gap.max() > 0.9 * reach  # the drive did saturate
