"""Every script in examples/ runs (lean settings), so none rots; the LbcsPolicy one ends as the CLI does."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(name, *args):
    result = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout


@pytest.mark.parametrize("platform", ["wheeled", "ideal"])
def test_lbcs_policy_example_ends_as_mm_mujoco_run(platform):
    out = _run("lbcs_policy.py", "--backend", "mujoco", "--platform", platform, "--t-max", "1.0")
    env_line, run_line = out.strip().splitlines()
    assert env_line.startswith("environment: timeout") and run_line.startswith("mm-mujoco run: timeout")


@pytest.mark.slow
def test_lbcs_policy_example_reaches_the_target_as_mm_mujoco_run(tmp_path):
    config = tmp_path / "near.yaml"  # the paper robot, a 20 m workspace, 2 + 2 random obstacles
    config.write_text(
        "workspace: {width: 20.0, height: 20.0}\n"
        "target: {center: [12.0, 9.0], radius: 0.5}\n"
        "obstacles: {random: {seed: 0, ellipses: 2, rods: 2}}\n"
        "sim: {t_max: 80.0}\n"
    )
    out = _run("lbcs_policy.py", str(config), "--backend", "mujoco", "--platform", "ideal")
    env_line, run_line = out.strip().splitlines()
    assert env_line.startswith("environment: reached") and run_line.startswith("mm-mujoco run: reached")


def test_baselines_example_compares_three_policies_by_outcome():
    lines = _run("baselines.py", "--t-max", "0.5").strip().splitlines()
    assert lines[0].split()[:2] == ["policy", "outcome"]
    assert [line.split()[0] for line in lines[1:]] == ["lbcs", "proportional", "random"]


def test_gain_sweep_example_runs_each_gain():
    lines = _run("gain_sweep.py", "--deltas", "100", "500", "--t-max", "0.5").strip().splitlines()
    assert [line.split()[0] for line in lines[1:]] == ["100", "500"]
    assert all(line.split()[1] == "timeout" for line in lines[1:])
