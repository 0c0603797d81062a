"""Moving obstacles in the ODE backend: a solver that creeps (an obstacle pins the robot) ends the
run with a recorded outcome naming the obstacle, keeping every sample computed; fixed obstacles
are never judged so."""

from collections import deque

import numpy as np
import pytest
from scipy import integrate

import mm_mujoco as mm
from mm_mujoco.ode import backend as ode
from mm_mujoco.robot_models.moving import MovingLoop

CREEP = 1e-8  # [s] the fake solver's steps after its first one (the creeping scale measured)


def _scene(moving: bool, **sim):
    rod = {"start": [12.0, 2.0], "end": [12.0, 6.0]}
    if moving:
        rod["motion"] = {"type": "linear", "velocity": [-0.2, 0.0]}
    return mm.load_scenario({"obstacles": {"rods": [rod]}, "sim": {"output_dt": 0.1, **sim}})


class _Hold(integrate.DenseOutput):
    def __init__(self, t_old, t, y):
        super().__init__(t_old, t)
        self.y = y

    def _call_impl(self, t):
        return self.y if np.ndim(t) == 0 else np.repeat(self.y[:, None], np.size(t), axis=1)


class _Creeping(integrate.OdeSolver):
    """One step of 0.35 s, then steps of :data:`CREEP` s, the state held; finished after
    ``budget`` steps."""

    budget = 600

    def __init__(self, fun, t0, y0, t_bound, rtol, atol, jac, max_step=np.inf):
        super().__init__(fun, t0, y0, t_bound, vectorized=False)
        self.t_old, self.steps = t0, 0

    def _step_impl(self):
        self.t_old, self.t = self.t, self.t + (0.35 if self.steps == 0 else CREEP)
        self.steps += 1
        if self.steps >= self.budget:
            self.t_bound = self.t  # the base class then reports "finished"
        return True, None

    def _dense_output_impl(self):
        return _Hold(self.t_old, self.t, self.y)


@pytest.fixture
def creeping(monkeypatch):
    monkeypatch.setitem(ode._SOLVERS, "LSODA", _Creeping)
    monkeypatch.setattr(ode, "_CREEP_STEPS", 200)  # the rule's window, shortened for the test


def test_a_creeping_solver_among_moving_obstacles_ends_the_run_naming_the_obstacle(creeping):
    run = ode.simulate(_scene(moving=True, t_max=50.0))
    # far from every barrier: the stuck rule's verdict for steps collapsed away from them
    assert run.outcome == "diverged", run.message
    assert "pinned: rod 0" in run.message and "moving at 0.2 m/s" in run.message
    t_end = 0.35 + 200 * CREEP  # the step that completed the window
    assert run.t[-1] == pytest.approx(t_end, abs=1e-12)
    np.testing.assert_allclose(run.t[:-1], [0.0, 0.1, 0.2, 0.3], atol=1e-12)  # every sample kept
    assert run.extra_summary["solver_steps"] >= 0


def test_fixed_obstacles_are_never_judged_creeping(creeping):
    run = ode.simulate(_scene(moving=False, t_max=50.0))
    assert run.outcome == "timeout" and "pinned" not in run.message, run.message
    assert run.t[-1] == pytest.approx(0.35 + (_Creeping.budget - 1) * CREEP, abs=1e-12)


def test_the_creep_rule_counts_steps_against_simulated_time():
    times = deque(np.arange(ode._CREEP_STEPS + 1) * (0.99 * ode._CREEP_SPAN_S / ode._CREEP_STEPS))
    assert ode._crept(times)
    times.append(times[-1] + 0.02 * ode._CREEP_SPAN_S)  # the window now spans more than the limit
    times.popleft()
    assert not ode._crept(times)
    assert not ode._crept(deque([0.0] * ode._CREEP_STEPS))  # a window not yet full


def test_nearest_names_the_obstacle_and_its_closing_speed():
    sc = _scene(moving=True)
    loop = MovingLoop(sc)
    x = sc.initial_state
    text = loop.nearest(0.0, x)
    assert text.startswith("rod 0 nearest body 0"), text
    # the rod moves at −0.2 m/s in x towards the platform at x < 12: closing at the full speed
    assert "closing at 0.2 m/s" in text
    away = mm.load_scenario(
        {
            "obstacles": {
                "rods": [
                    {
                        "start": [12.0, 2.0],
                        "end": [12.0, 6.0],
                        "motion": {"type": "linear", "velocity": [0.2, 0.0]},
                    }
                ]
            }
        }
    )
    assert "closing at -0.2 m/s" in MovingLoop(away).nearest(0.0, away.initial_state)


def test_a_fixed_nearest_obstacle_is_named_with_the_nearest_moving_one():
    rods = [
        {"start": [8.0, 2.0], "end": [8.0, 6.0]},
        {"start": [14.0, 2.0], "end": [14.0, 6.0], "motion": {"type": "linear", "velocity": [0.0, 0.3]}},
    ]
    sc = mm.load_scenario({"obstacles": {"rods": rods}})
    text = MovingLoop(sc).nearest(0.0, sc.initial_state)
    assert text.startswith("rod 0 ") and "moving at 0 m/s" in text, text
    assert "; nearest moving: rod 1 " in text and "moving at 0.3 m/s" in text


def test_obstacles_drawn_at_speed_zero_are_the_fixed_layout():
    from mm_mujoco.config.load import bundled_config_path, load_yaml

    raw = load_yaml(bundled_config_path("paper_guided.yaml"))
    fixed = mm.load_scenario(raw)
    still = mm.load_scenario(
        raw, overrides=[("obstacles.random.moving", {"fraction": 0.25, "speed": [0.0, 0.0]})]
    )
    moving = mm.load_scenario(
        raw, overrides=[("obstacles.random.moving", {"fraction": 0.25, "speed": [0.5, 0.5]})]
    )
    assert not still.moving and moving.moving
    for name in ("ellipse_center", "ellipse_axes", "ellipse_angle", "rod_start", "rod_end"):
        np.testing.assert_array_equal(getattr(still, name), getattr(fixed, name))
    drawn = [m is not None for m in (*moving.ellipse_motion, *moving.rod_motion)]
    assert sum(drawn) == round(0.25 * len(drawn))  # speed > 0: the same share moves


def test_the_compiled_history_gives_scipys_dense_output_within_rounding():
    sc = mm.load_scenario(
        {
            "obstacles": {
                "rods": [
                    {
                        "start": [12.0, 2.0],
                        "end": [12.0, 6.0],
                        "motion": {"type": "linear", "velocity": [-0.2, 0.0]},
                    }
                ]
            },
        }
    )
    loop = MovingLoop(sc)
    solver = ode._solver(sc, 0.0, sc.initial_state.copy(), loop=loop)
    orders = set()
    for _ in range(300):
        t_old = solver.t
        solver.step()
        times = t_old + ode._INSIDE_FRACTIONS * (solver.t - t_old)
        rough = ode._nordsieck_states(*ode._lsoda_history(solver), solver.n, solver.t, times)
        exact = solver.dense_output()(times)
        assert np.allclose(rough, exact, rtol=1e-12, atol=1e-12)
        orders.add(int(ode._lsoda_history(solver)[1][13]))
    assert len(orders) > 1  # several orders of the history met
    assert ode._lsoda_history(integrate.BDF(lambda t, x: -x, 0.0, np.ones(2), 1.0)) is None


def _stepped(sc, loop=None, steps=300):
    """(solver, t_old) after each of ``steps`` LSODA steps of the closed loop."""
    solver = ode._solver(sc, 0.0, sc.initial_state.copy(), loop=loop)
    for _ in range(steps):
        t_old = solver.t
        solver.step()
        yield solver, t_old


@pytest.mark.parametrize("moving", [False, True])
def test_the_output_samples_are_scipys_dense_output_bit_for_bit(moving):
    rod = {"start": [12.0, 2.0], "end": [12.0, 6.0]}
    if moving:
        rod["motion"] = {"type": "linear", "velocity": [-0.2, 0.0]}
    sc = mm.load_scenario({"obstacles": {"rods": [rod]}})
    dropped = 0
    for solver, t_old in _stepped(sc, MovingLoop(sc) if moving else None):
        times = [t_old + f * (solver.t - t_old) for f in (0.0, 0.3, 0.9, 1.0)]
        samples, dense = ode._samples(solver, times)
        assert dense is None  # LSODA's: no interpolant built
        exact = solver.dense_output()
        for tk, xk in samples:
            assert np.array_equal(xk, exact(tk))
        iwork = ode._lsoda_history(solver)[1]
        dropped += int(iwork[14] < iwork[13])
    assert dropped  # steps whose order is to drop (the last column rescaled) were met
    bdf = integrate.BDF(lambda t, x: -x, 0.0, np.ones(2), 1.0)
    bdf.step()
    samples, dense = ode._samples(bdf, [0.5 * bdf.t])
    assert dense is not None and np.array_equal(samples[0][1], dense(0.5 * bdf.t))


def test_the_one_call_inside_the_step_check_is_the_history_then_the_crossing_kernel():
    from mm_mujoco.lbcs.motion import obstacle_minima_kernel

    rods = [
        {"start": [12.0, 2.0], "end": [12.0, 6.0], "motion": {"type": "linear", "velocity": [-0.2, 0.0]}},
        {"start": [3.0, 8.0], "end": [6.0, 8.0]},
    ]
    ellipses = [{"center": [5.0, 12.0], "axes": [1.0, 0.5], "angle": 0.4, "motion": {"spin": 0.3}}]
    sc = mm.load_scenario({"obstacles": {"rods": rods, "ellipses": ellipses}})
    loop = MovingLoop(sc)
    for solver, t_old in _stepped(sc, loop, 100):
        history = ode._lsoda_history(solver)
        one = ode._rough_minima(
            *history, solver.n, t_old, solver.t, ode._INSIDE_FRACTIONS, loop.crossing_args
        )
        times = t_old + ode._INSIDE_FRACTIONS * (solver.t - t_old)
        rough = ode._nordsieck_states(*history, solver.n, solver.t, times)
        assert one == obstacle_minima_kernel(times, rough, *loop.crossing_args)
        assert np.isfinite(one).all()
