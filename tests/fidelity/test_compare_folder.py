"""A comparison folder (``mm-mujoco compare --out D``) is a transaction as a run folder is.

What could go wrong without it: ``scenario.yaml`` written into D before the runs, so a failed rerun
leaves the new scenario beside the old report; a rerun with fewer platforms keeping the old
``mujoco_wheeled/``; a second comparison into D not refused; a non-empty folder of other files
written into.
"""

import os
import shutil

import pytest
from helpers import FREE, beside, snapshot

import mm_mujoco.fidelity.measure
import mm_mujoco.sim.backend
from mm_mujoco.cli import main
from mm_mujoco.runs.rundir import COMPARE_MARKERS, RunDir

QUICK = ["compare", FREE, "--set", "sim.t_max=0.5", "--platform", "ideal"]
FILES = ["fidelity.json", "fidelity.md", "figures", "index.html", "mujoco_ideal", "ode", "scenario.yaml"]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("compared") / "c"
    assert main([*QUICK, "--out", str(out)]) == 0
    return out


@pytest.fixture
def old(tmp_path, finished):
    """A finished comparison that also holds the wheeled run of an earlier ``--platform both``."""
    out = tmp_path / "cmp" / "c"
    shutil.copytree(finished, out)
    shutil.copytree(finished / "mujoco_ideal", out / "mujoco_wheeled")
    return out


@pytest.mark.e2e
def test_a_rerun_replaces_the_comparison_whole(old):
    assert main([*QUICK, "--set", "sim.t_max=0.3", "--out", str(old)]) == 0
    assert sorted(p.name for p in old.iterdir()) == FILES  # the old mujoco_wheeled/ is gone
    for scenario in (old / "scenario.yaml", old / "ode" / "scenario.yaml"):
        assert "t_max: 0.3" in scenario.read_text()
    assert beside(old) == []


@pytest.mark.e2e
@pytest.mark.parametrize(
    "module, name, error, status",
    [
        (mm_mujoco.sim.backend, "simulate", KeyboardInterrupt(), 130),  # Ctrl-C after the ODE run
        (mm_mujoco.fidelity.measure, "measure_all", RuntimeError("report failed"), 1),  # after both runs
    ],
)
def test_a_failed_or_interrupted_rerun_leaves_the_old_comparison_untouched(old, monkeypatch, module, name,
                                                                           error, status):  # fmt: skip
    before = snapshot(old)

    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(module, name, fail)
    assert main([*QUICK, "--set", "sim.t_max=0.3", "--out", str(old)]) == status
    assert snapshot(old) == before
    assert beside(old) == []


@pytest.mark.e2e
def test_a_second_comparison_into_a_folder_in_use_exits_2_naming_the_holder(tmp_path, capsys):
    out = tmp_path / "c"
    with RunDir(out, markers=COMPARE_MARKERS):  # a comparison in progress (flock: per open file)
        assert main([*QUICK, "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"mm-mujoco compare: error: {out} is in use by another run (pid {os.getpid()})"
    )
    assert not out.exists() and beside(out) == []


@pytest.mark.e2e
def test_a_folder_that_is_not_a_comparison_is_refused_before_writing(tmp_path, finished, capsys):
    other = tmp_path / "thesis"
    other.mkdir()
    (other / "thesis.tex").write_text("precious")
    run = tmp_path / "run"
    shutil.copytree(finished / "ode", run)  # a run folder is not a comparison folder either
    before = snapshot(run)
    existing = tmp_path / "file.txt"
    existing.write_text("precious")
    refused = "not empty and not a comparison folder"
    for out, fragment in [(other, f"{refused} (no scenario.yaml and fidelity.json)"), (run, refused),
                          (existing, "is an existing file")]:  # fmt: skip
        assert main([*QUICK, "--out", str(out)]) == 2
        assert fragment in capsys.readouterr().err
    assert sorted(p.name for p in other.iterdir()) == ["thesis.tex"]
    assert snapshot(run) == before and existing.read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt", "run", "thesis"]


@pytest.mark.e2e
def test_index_pages_name_the_published_folder_not_its_staging_folder(finished, tmp_path):
    """Every file is written in ``.D.staging-…``: the pages must still name D (on main they
    named the staging folder)."""
    assert "<h1>c: MuJoCo against the ideal ODE model</h1>" in (finished / "index.html").read_text()
    assert main(["run", FREE, "--set", "sim.t_max=0.2", "--no-figures", "--out", str(tmp_path / "r")]) == 0
    page = (tmp_path / "r" / "index.html").read_text()
    assert "<title>r — mm_mujoco run</title>" in page and "staging" not in page
