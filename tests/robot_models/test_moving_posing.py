"""The moving loop's compiled posing: the obstacles it poses in place at any time, in any order,
are the motion functions' poses bit for bit, its kernels read them, and its crossing check finds
every moving barrier a Python reference finds."""

import numpy as np
import pytest
from helpers import random_legal_states

import mm_mujoco as mm
from mm_mujoco import outcomes
from mm_mujoco.lbcs import motion, potentials
from mm_mujoco.robot_models import model_of
from mm_mujoco.robot_models.moving import MovingLoop

MOTIONS = (
    {"type": "linear", "velocity": [0.3, -0.2]},
    {"type": "linear", "velocity": [0.4, 0.1], "segment": 3.0},
    {"type": "circle", "center": [20.0, 22.0], "omega": 0.2},
    {"type": "path", "waypoints": [[26.0, 20.0], [26.0, 26.0]], "speed": 0.5, "loop": True},
    {"type": "path", "waypoints": [[8.0, 20.0], [8.0, 26.0], [14.0, 26.0]], "speed": 0.7},
)


def _scenario():
    ellipses = [
        {"center": [20.0, 20.0], "axes": [2.5, 1.0], "angle": 0.3, "motion": {**MOTIONS[2], "spin": 0.4}},
        {"center": [12.0, 30.0], "axes": [1.0, 2.0], "angle": 1.0},
        {"center": [30.0, 30.0], "axes": [1.5, 1.0], "angle": 0.0, "motion": MOTIONS[0]},
    ]
    rods = [
        {"start": [30.0, 12.0], "end": [33.0, 14.0], "motion": MOTIONS[1]},
        {"start": [25.0, 19.0], "end": [25.0, 22.0], "motion": MOTIONS[3]},
        {"start": [8.0, 18.0], "end": [9.0, 19.0], "motion": MOTIONS[4]},
        {"start": [4.0, 4.0], "end": [6.0, 4.0]},
    ]
    return mm.load_scenario({"obstacles": {"ellipses": ellipses, "rods": rods}})


@pytest.fixture(scope="module")
def scene():
    return _scenario()


def test_posed_in_place_equals_the_motion_functions_at_many_times(scene):
    loop = MovingLoop(scene)
    rng = np.random.default_rng(4)
    times = np.concatenate([rng.uniform(0.0, 400.0, 300), [0.0, 0.0, 12.5, 12.5, 1e-9]])
    rng.shuffle(times)
    model = model_of(scene)
    x = random_legal_states(scene, 1, seed=1)[0]
    for t in times:
        pose, args = loop.at(t)
        expected = motion.scenario_poses(scene, t)
        for name in motion.ObstaclePoses._fields:
            assert np.array_equal(getattr(pose, name), getattr(expected, name)), (t, name)
            assert not getattr(pose, name).flags.writeable
        posed = motion.posed_args(loop.args, loop.slots, expected)
        assert np.array_equal(model.rhs_kernel(x, *args), model.rhs_kernel(x, *posed))
        avoid = motion.posed_args(loop.avoid_args, loop.avoid_slots, expected)
        assert np.array_equal(loop.family_minima(t, x), model.family_minima(avoid, x))
    assert np.any(loop.at(100.0)[0].rod_velocity) and np.any(loop.at(7.0)[0].ell_spin)


def _reference_minima(scene, t, x):
    """(min EO, min RO) at (t, x) from the Python avoidance functions on the posed parameters."""
    params = motion.posed_params(scene.params, motion.scenario_poses(scene, t))
    values = potentials.avoidance(params, x)
    return float(values["EO"].min()), float(values["RO"].min())


def test_the_crossing_check_finds_the_moving_barriers_the_reference_finds(scene):
    loop = MovingLoop(scene)
    floors = outcomes.barrier_floors(scene)
    rng = np.random.default_rng(6)
    found = {True: 0, False: 0}
    for x in random_legal_states(scene, 30, seed=7):
        times = np.sort(rng.uniform(0.0, 200.0, 3))
        states = np.repeat(x[:, None], 3, axis=1)
        reference = [_reference_minima(scene, t, x) for t in times]
        least = (min(r[0] for r in reference), min(r[1] for r in reference))
        for family in (0, 1):  # a floor just above the least value crosses; just below, not
            for shift, crossed in ((1e-9, True), (-1e-9, False)):
                shifted = floors.copy()
                shifted[1 + family] = least[family] + shift * max(1.0, abs(least[family]))
                if not crossed:  # the other family well below its own least value
                    shifted[2 - family] = least[1 - family] - 1.0
                assert loop.crossed(times, states, shifted) == crossed
                found[crossed] += 1
    assert found[True] and found[False]


def test_only_the_obstacles_that_move_or_turn_are_posed_at_each_time():
    ellipses = [
        {"center": [20.0, 20.0], "axes": [2.5, 1.0], "angle": 0.3, "motion": {"spin": 0.4}},  # turns only
        {"center": [12.0, 30.0], "axes": [1.0, 2.0], "angle": 1.0},
    ]
    rods = [
        {"start": [4.0, 4.0], "end": [6.0, 4.0]},
        {"start": [30.0, 12.0], "end": [33.0, 14.0], "motion": MOTIONS[0]},
    ]
    sc = mm.load_scenario({"obstacles": {"ellipses": ellipses, "rods": rods}})
    assert motion.moving_rows(sc.motion).tolist() == [0, 3]  # ellipses first, then rods
    loop = MovingLoop(sc)
    x = random_legal_states(sc, 1, seed=2)[0]
    for t in (3.0, 0.0, 250.0, 3.0):
        loop.at(t)
        loop.crossed(np.array([t + 7.0]), x[:, None], np.zeros(5))  # poses its own scratch arrays
        pose, _ = loop.at(t)  # the poses at t, kept
        expected = motion.scenario_poses(sc, t)
        for name in motion.ObstaclePoses._fields:
            assert np.array_equal(getattr(pose, name), getattr(expected, name)), (t, name)
