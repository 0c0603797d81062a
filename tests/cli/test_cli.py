import json
import subprocess
import sys

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.cli import main


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "mm_mujoco", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.e2e
def test_run_writes_the_run_directory_contract(tmp_path):
    out = tmp_path / "run"
    status = main(
        ["run", "configs/obstacle_free.yaml", "--backend", "ode", "--out", str(out), "--set", "sim.t_max=30"]
    )
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["backend"] == "ode" and summary["outcome"] == "timeout"
    assert set(summary["min_avoidance"]) == {"W", "EO", "RO", "S", "U"}
    for key in ("t_final", "final_distance", "wall_time_s"):
        assert isinstance(summary[key], float)
    with np.load(out / "trajectory.npz") as data:
        assert {"t", "state", "u", "L", "Ldot", "min_W", "min_EO", "min_RO", "min_S", "min_U"} <= set(
            data.files
        )
        assert data["state"].shape == (data["t"].size, 11) and data["u"].shape == (data["t"].size, 5)
    assert (out / "scenario.yaml").exists()
    assert len(list((out / "figures").glob("*.png"))) >= 7


@pytest.mark.e2e
@pytest.mark.slow
def test_running_the_resolved_scenario_reproduces_the_run_bit_for_bit(tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    assert main(["run", "--out", str(first), "--no-figures", "--set", "sim.t_max=20"]) == 0
    assert main(["run", str(first / "scenario.yaml"), "--out", str(second), "--no-figures"]) == 0
    with np.load(first / "trajectory.npz") as a, np.load(second / "trajectory.npz") as b:
        np.testing.assert_array_equal(a["state"], b["state"])
    assert (first / "scenario.yaml").read_text() == (second / "scenario.yaml").read_text()


@pytest.mark.e2e
@pytest.mark.parametrize(
    "args, fragment",
    [
        (["run", "missing.yaml"], "no such config file"),
        (["run", "--set", "gains.deltaa=3"], "did you mean 'delta'"),
        (["run", "configs/obstacle_free.yaml", "--seed", "3"], "no obstacles.random block"),
        (["run", "--set", "initial.v0=9"], "|v0| must be < 5"),
        (["run", "--video"], "--video: needs --backend mujoco"),
        (["run", "--backend", "mujoco", "--video", "--camera", "top"], "--camera: 'top' is not one of"),
        (["run", "--backend", "mujoco", "--video", "--size", "12x7"], "--size"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, args, fragment):
    out = tmp_path / "never"
    result = _cli(*args, "--out", str(out))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in result.stderr
    assert not out.exists()


@pytest.mark.e2e
def test_bundled_config_works_from_any_folder(tmp_path):
    result = _cli("run", "--out", "here", "--no-figures", "--set", "sim.t_max=1", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "here" / "summary.json").exists()


def test_internal_error_exits_1_with_one_line_and_debug_shows_the_traceback(tmp_path, monkeypatch, capsys):
    import mm_mujoco.ode.backend

    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(mm_mujoco.ode.backend, "simulate", broken)
    assert main(["run", "--out", str(tmp_path / "x"), "--set", "sim.t_max=1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "RuntimeError: solver exploded" in err[0] and "--debug" in err[0]
    with pytest.raises(RuntimeError, match="solver exploded"):
        main(["--debug", "run", "--out", str(tmp_path / "y"), "--set", "sim.t_max=1"])


def test_library_errors_name_the_option_and_the_command_its_flag(tmp_path):
    from mm_mujoco import api
    from mm_mujoco.cli import as_flags

    with pytest.raises(mm.ConfigError) as caught:
        api.execute(mm.load_scenario(), tmp_path / "r", backend="ode", video={})
    assert str(caught.value) == "video: needs backend='mujoco'"
    assert as_flags(str(caught.value)) == "--video: needs --backend mujoco"
    assert (
        as_flags("workers: expected a positive integer, got 0")
        == "--workers: expected a positive integer, got 0"
    )
    assert as_flags("gains.delta: must be > 0, got -1") == "gains.delta: must be > 0, got -1"
    # the video verbs' workers are the render workers; keyword phrases become flags too
    assert (
        as_flags("workers: 0 is not a whole number", "render") == "--render-workers: 0 is not a whole number"
    )
    assert as_flags("camera: names single-camera videos; layout='split' draws", "run") == (
        "--camera: names single-camera videos; --layout split draws"
    )
    assert as_flags("/r/video.mp4: exists; force=True replaces it (or camera=NAME writes it)") == (
        "/r/video.mp4: exists; --force replaces it (or --camera NAME writes it)"
    )


def test_the_command_builds_one_video_options_and_passes_it_down(tmp_path, monkeypatch):
    """render: the checked VideoOptions reaches render_run_dir as it is (no keywords to check again)."""
    from mm_mujoco import cli
    from mm_mujoco.render import video as render

    seen = {}

    def fake_render_run_dir(run_dir, *, progress=None, options=None, **keywords):
        seen.update(options=options, keywords=keywords)
        return []

    monkeypatch.setattr(render, "render_run_dir", fake_render_run_dir)
    assert cli.main(["render", str(tmp_path), "--size", "64x48", "--fps", "12", "--render-workers", "1"]) == 0
    assert seen["keywords"] == {}
    assert seen["options"] == render.video_options(size=(64, 48), fps=12, workers=1)
