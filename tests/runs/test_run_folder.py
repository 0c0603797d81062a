"""A run folder always holds exactly one run: data is never lost or mixed.

Through the real command: a rerun replaces the folder whole; a failed, interrupted, killed or
disk-full rerun leaves it untouched and leaves no temporary anywhere; a second run into a folder
in use is refused; a video is never left truncated under its final name.
"""

import errno
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import FREE, beside, snapshot

import mm_mujoco.ode.backend
import mm_mujoco.report.plots
from mm_mujoco.cli import main
from mm_mujoco.cli.support import Terminated
from mm_mujoco.runs.rundir import RunDir

QUICK = [FREE, "--set", "sim.t_max=2"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("finished") / "r"
    assert main(["run", *QUICK, "--out", str(out)]) == 0
    (out / "model.xml").write_text("<mujoco/>")
    return out


@pytest.fixture
def old_run(tmp_path, finished_run):
    """A finished run folder with figures and a stray model.xml of an earlier MuJoCo run."""
    out = tmp_path / "runs" / "r"
    shutil.copytree(finished_run, out)
    return out


@pytest.mark.e2e
def test_a_rerun_replaces_the_folder_whole(old_run):
    assert (old_run / "figures").is_dir()
    assert main(["run", *QUICK, "--set", "sim.t_max=1", "--no-figures", "--out", str(old_run)]) == 0
    assert sorted(p.name for p in old_run.iterdir()) == ["index.html", "scenario.yaml", "summary.json", "trajectory.npz"]
    with np.load(old_run / "trajectory.npz") as data:
        assert data["t"][-1] == pytest.approx(1.0)
    assert beside(old_run) == []


def _fail_on_call(monkeypatch, module, name, error, after=0):
    real, calls = getattr(module, name), []

    def flaky(*args, **kwargs):
        calls.append(1)
        if len(calls) > after:
            raise error
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, flaky)


def _signal_in_compiled_code():
    """What a SIGTERM during a numba call raises: the dispatcher's SystemError, caused by the
    handler's Terminated (measured: 2 of 7 SIGTERMs 0.4-0.6 s into an ODE run ended as 'internal
    error', exit 1, before the CLI looked behind it)."""
    error = SystemError("CPUDispatcher(<function _control_kernel>) returned a result with an exception set")
    error.__cause__ = Terminated(signal.SIGTERM)
    return error


@pytest.mark.e2e
@pytest.mark.parametrize(
    "where, error, status",
    [
        ("simulation", RuntimeError("solver exploded"), 1),
        ("simulation", _signal_in_compiled_code(), 128 + signal.SIGTERM),
        ("figures", KeyboardInterrupt(), 130),  # Ctrl-C after 2 of 7 figures
        ("trajectory", OSError(errno.ENOSPC, "No space left on device"), 2),  # a full disk: an I/O fault
    ],
)
def test_a_failed_or_interrupted_rerun_leaves_the_old_run_untouched(old_run, monkeypatch, where, error, status):
    before = snapshot(old_run)
    if where == "simulation":
        _fail_on_call(monkeypatch, mm_mujoco.ode.backend, "simulate", error)
    elif where == "figures":
        _fail_on_call(monkeypatch, mm_mujoco.report.plots, "save_figure", error, after=2)
    else:
        real = np.savez_compressed

        def disk_full(file, **arrays):
            real(file, **arrays)  # the bytes land, then the disk is full
            raise error

        monkeypatch.setattr(np, "savez_compressed", disk_full)
    assert main(["run", *QUICK, "--set", "sim.t_max=1", "--out", str(old_run)]) == status
    assert snapshot(old_run) == before
    assert beside(old_run) == []


@pytest.mark.e2e
def test_a_run_interrupted_by_sigterm_cleans_up_and_leaves_the_old_run(old_run):
    before = snapshot(old_run)
    proc = subprocess.Popen([sys.executable, "-m", "mm_mujoco", "run", FREE, "--set", "sim.t_max=100000",
                             "--out", str(old_run)], stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not any(".staging-" in name for name in beside(old_run)):  # the run has started
            assert proc.poll() is None and time.monotonic() < deadline, "the run never started"
            time.sleep(0.05)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted (signal SIGTERM)" in err and "Traceback" not in err
    assert snapshot(old_run) == before
    assert beside(old_run) == []


@pytest.mark.e2e
def test_a_second_run_into_a_folder_in_use_exits_2_naming_the_holder(tmp_path):
    out = tmp_path / "r"
    with RunDir(out):  # a run in progress in this process
        result = subprocess.run([sys.executable, "-m", "mm_mujoco", "run", *QUICK, "--out", str(out)],
                                capture_output=True, text=True)  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.strip() == f"mm-mujoco run: error: {out} is in use by another run (pid {os.getpid()})"
    assert not out.exists()


@pytest.mark.e2e
def test_a_non_empty_folder_that_is_not_a_run_folder_is_refused(tmp_path, capsys):
    (tmp_path / "thesis.tex").write_text("precious")
    assert main(["run", *QUICK, "--out", str(tmp_path)]) == 2
    assert "not empty and not a run folder" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis.tex"]
