import json

import numpy as np
from helpers import chain_config

import mm_mujoco as mm
from mm_mujoco.runs.results import Run, load_run, write_json, write_run


def test_non_finite_numbers_are_written_as_null(tmp_path):
    write_json(tmp_path / "s.json", {"a": float("nan"), "b": [np.float64("inf"), 1.5], "c": np.int64(3)})
    assert json.loads((tmp_path / "s.json").read_text()) == {"a": None, "b": [None, 1.5], "c": 3}


def test_a_diverged_run_keeps_its_samples_on_disk(tmp_path):
    """A run whose last sample is non-finite still writes trajectory.npz and summary.json."""
    sc = mm.load_scenario(chain_config(1))
    states = np.vstack([sc.initial_state, np.full(sc.initial_state.size, np.nan)])
    run = Run(
        scenario=sc,
        backend="ode",
        outcome="diverged",
        t=np.array([0.0, 0.02]),
        state=states,
        u=np.zeros((2, 3)),
        L=np.array([1.0, np.nan]),
        Ldot=np.array([-1.0, np.nan]),
        minima=np.array([[1.0] * 5, [np.nan] * 5]),
    )
    write_run(run, tmp_path, figures=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["outcome"] == "diverged" and summary["final_distance"] is None
    np.testing.assert_array_equal(load_run(tmp_path).state[0], sc.initial_state)
