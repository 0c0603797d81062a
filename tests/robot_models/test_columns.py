"""Named columns: trajectory.npz carries state_names/u_names, load_run returns them, Run.frame()."""

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.robot_models.columns import column_names


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    api.execute(mm.load_scenario({"sim": {"t_max": 0.5}}), out, figures=False)
    return out


def test_names_follow_the_paper_state_order():
    cols = column_names(
        mm.load_scenario(
            {
                "robot": {"links": [1.0, 1.0], "limits": {"omega_max": [1, 1]}},
                "initial": {"theta": [0, 1, -1], "omega": [0, 0, 0]},
            }
        )
    )
    assert cols.state == ("x", "y", "theta0", "theta1", "theta2", "v0", "omega0", "omega1", "omega2")
    assert cols.u == ("u1", "u2", "u3", "u4")


def test_trajectory_npz_names_its_columns(run_dir):
    with np.load(run_dir / "trajectory.npz") as data:  # no pickle needed: plain string arrays
        assert data["state_names"].shape == (data["state"].shape[1],)
        assert data["u_names"].shape == (data["u"].shape[1],)
        assert list(data["state_names"][:3]) == ["x", "y", "theta0"]


def test_load_run_returns_the_names_with_the_arrays(run_dir):
    run = mm.load_run(run_dir)
    with np.load(run_dir / "trajectory.npz") as data:
        assert run.state_names == tuple(data["state_names"])
        assert run.u_names == tuple(data["u_names"])
        np.testing.assert_array_equal(run.state, data["state"])
    assert not any(key.endswith("_names") for key in run.extra_arrays)


def test_frame_is_one_named_column_per_signal(run_dir):
    run = mm.load_run(run_dir)
    table = run.frame()
    assert list(table)[:3] == ["t", "x", "y"]
    assert all(column.shape == run.t.shape for column in table.values())
    np.testing.assert_array_equal(table["omega0"], run.state[:, run.state_names.index("omega0")])
    np.testing.assert_array_equal(table["u2"], run.u[:, 1])
    assert {"L", "Ldot", "min_W", "min_U"} <= set(table)


def test_frame_splits_2d_extras_by_name_or_index(run_dir):
    run = mm.load_run(run_dir)
    run.extra_arrays["target"] = np.zeros((run.t.size, 2))
    run.extra_arrays["unnamed"] = np.ones((run.t.size, 3))
    table = run.frame()
    assert {"target_x", "target_y", "unnamed[0]", "unnamed[2]"} <= set(table)
