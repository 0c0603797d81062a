"""The ideal model never leaves the barrier domain D(L): a step that would is retried with a
smaller one, and a solver that cannot stay inside says so as ``constraint_violation``, never as
``collision`` (within a leg L never rises, so the exact model reaches no barrier)."""

import numpy as np
import pytest
from scipy import integrate

import mm_mujoco as mm
from mm_mujoco import outcomes
from mm_mujoco.config.load import bundled_config_path, load_yaml
from mm_mujoco.ode import backend as ode


def _one_obstacle(**sim):
    raw = load_yaml(bundled_config_path("obstacle_free.yaml"))
    raw["obstacles"] = {"ellipses": [{"center": [9.0, 5.0], "axes": [1.0, 1.0], "angle": 0.0}], "rods": []}
    raw["sim"] = {**raw["sim"], **sim}
    return mm.load_scenario(raw)


def _inside(run):
    """Every recorded sample strictly inside D(L) (each family above its zero floor)."""
    return bool(np.all(run.minima > outcomes.barrier_floors(run.scenario)))


class _Solvers:
    """A stand-in for the stiff solvers, recording the max_step of each one built."""

    def __init__(self, build):
        self.build, self.max_steps = build, []

    def __call__(self, fun, t0, y0, t_bound, rtol, atol, jac, max_step=np.inf):
        self.max_steps.append(max_step)
        return self.build(fun, t0, y0, t_bound, max_step)


def _leaping(fun, t0, y0, t_bound, max_step, leap=0.2):
    """An explicit solver with no error control to speak of: steps of up to ``leap`` s, far past
    the stable step of the stiff closed loop (on main its first step lands beyond a wall)."""
    h = min(leap, max_step, t_bound - t0)
    return integrate.RK23(fun, t0, y0, t_bound, rtol=1e3, atol=1e3, first_step=h, max_step=h)


class _Hold(integrate.DenseOutput):
    def __init__(self, t_old, t, y):
        super().__init__(t_old, t)
        self.y = y

    def _call_impl(self, t):
        return self.y if np.ndim(t) == 0 else np.repeat(self.y[:, None], np.size(t), axis=1)


class _IntoTheWall(integrate.OdeSolver):
    """Every step, however short, puts the end-effector beyond the left wall (x < 0)."""

    def __init__(self, fun, t0, y0, t_bound, max_step):
        super().__init__(fun, t0, y0, t_bound, vectorized=False)
        self.max_step = max_step

    def _step_impl(self):
        self.t_old, self.t = self.t, self.t + min(self.max_step, 0.1)
        self.y = self.y.copy()
        self.y[0] = -1.0
        return True, None

    def _dense_output_impl(self):
        return _Hold(self.t_old, self.t, self.y)


def test_a_step_that_would_leave_the_domain_is_retried_shorter(monkeypatch):
    """On main the leaping solver's first step is accepted: ``collision`` (W, U ≤ 0) at t = 0.2 s."""
    solvers = _Solvers(_leaping)
    monkeypatch.setitem(ode._SOLVERS, "LSODA", solvers)
    run = ode.simulate(_one_obstacle(t_max=2.0))
    assert run.outcome == "timeout", run.message
    assert _inside(run)
    capped = [h for h in solvers.max_steps if h < np.inf]
    assert capped and min(capped) < 0.2 * ode._RETRY_SHRINK  # it did retry, more than once


def test_a_solver_that_cannot_stay_inside_is_a_constraint_violation_not_a_collision(monkeypatch):
    """On main: ``collision`` with the end-effector recorded at x = −1 beyond the wall."""
    solvers = _Solvers(_IntoTheWall)
    monkeypatch.setitem(ode._SOLVERS, "LSODA", solvers)
    scenario = _one_obstacle(t_max=5.0)
    run = ode.simulate(scenario)
    assert run.outcome == "constraint_violation"
    assert outcomes.OUTSIDE in run.message and "W" in run.message
    assert _inside(run) and run.t_final == 0.0
    np.testing.assert_array_equal(run.state[-1], scenario.initial_state)
    assert min(solvers.max_steps) < ode._MIN_STEP_S


def test_a_non_finite_step_is_retried_and_only_the_shortest_one_diverges(monkeypatch):
    class _Nan(_IntoTheWall):
        def _step_impl(self):
            ok, message = super()._step_impl()
            self.y[:] = np.nan
            return ok, message

    monkeypatch.setitem(ode._SOLVERS, "LSODA", _Solvers(_Nan))
    run = ode.simulate(_one_obstacle(t_max=5.0))
    assert run.outcome == "diverged" and "non-finite" in run.message
    assert np.all(np.isfinite(run.state))


def test_barriers_the_solver_creeps_onto_are_constraint_violations_whatever_the_family(paper_scenario):
    floors = outcomes.barrier_floors(paper_scenario)
    for family in range(5):
        minima = np.ones(5)
        minima[family] = floors[family] / 2
        ending = outcomes.barrier_reached(paper_scenario, minima, 7.9, 1e-9)
        assert ending.outcome == "constraint_violation" and outcomes.OUTSIDE in ending.message


@pytest.mark.slow
def test_a_guided_run_with_a_small_delta_does_not_step_over_an_obstacle():
    """Seed 200 of paper_guided.yaml with gains.delta 100: on main LSODA steps over an obstacle's
    RO barrier and the run ends as ``collision`` at t = 7.95 s."""
    scenario = mm.load_scenario(bundled_config_path("paper_guided.yaml"), seed=200,
                                overrides=[("gains.delta", 100.0), ("sim.t_max", 30.0)])  # fmt: skip
    run = ode.simulate(scenario)
    assert run.outcome != "collision"
    assert _inside(run)
    if run.outcome == "constraint_violation":
        assert outcomes.OUTSIDE in run.message
