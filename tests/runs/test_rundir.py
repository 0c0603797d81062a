"""Run folders as transactions (mm_mujoco.runs.rundir): lock, stage, publish whole or not at all."""

import os
import subprocess
import sys

import pytest

from mm_mujoco.errors import RunDirError
from mm_mujoco.runs.rundir import RunDir, atomic_file, write_atomic


def _old_run(path, tag="old"):
    path.mkdir(parents=True)
    for name in ("scenario.yaml", "summary.json", "trajectory.npz", "model.xml"):
        (path / name).write_text(tag)
    return path


def _siblings(path):
    """Everything next to the run folder besides the folder itself (temporaries, locks, stages)."""
    return sorted(p.name for p in path.parent.iterdir() if p.name != path.name)


def _tree(path):
    return {str(p.relative_to(path)): p.read_text() for p in sorted(path.rglob("*")) if p.is_file()}


def test_a_commit_replaces_the_old_run_whole(tmp_path):
    out = _old_run(tmp_path / "run")
    with RunDir(out) as rd:
        rd.path("scenario.yaml").write_text("new")
        rd.path("summary.json").write_text("new")
        assert _tree(out)["scenario.yaml"] == "old"  # nothing visible until the commit
        rd.commit()
    assert _tree(out) == {"scenario.yaml": "new", "summary.json": "new"}  # no stale model.xml
    assert _siblings(out) == []


@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt(), OSError(28, "No space left")])
def test_a_failed_or_interrupted_rerun_leaves_the_old_run_untouched(tmp_path, error):
    out = _old_run(tmp_path / "run")
    before = _tree(out)
    with pytest.raises(type(error)), RunDir(out) as rd:
        rd.path("scenario.yaml").write_text("new")
        raise error
    assert _tree(out) == before and _siblings(out) == []


def test_a_failed_first_run_leaves_nothing_not_even_the_parent_folders(tmp_path):
    out = tmp_path / "a" / "b" / "run"
    with pytest.raises(RuntimeError), RunDir(out) as rd:
        rd.path("scenario.yaml").write_text("new")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_a_second_run_into_a_folder_in_use_is_refused_naming_the_holder(tmp_path):
    out = tmp_path / "run"
    with RunDir(out):
        with pytest.raises(RunDirError, match=f"is in use by another run \\(pid {os.getpid()}\\)"):
            RunDir(out).__enter__()
        code = "import sys; from mm_mujoco.runs.rundir import RunDir; RunDir(sys.argv[1]).__enter__()"
        other = subprocess.run([sys.executable, "-c", code, str(out)], capture_output=True, text=True)
        assert other.returncode != 0 and f"in use by another run (pid {os.getpid()})" in other.stderr
    with RunDir(out) as rd:  # released: the next run takes it
        rd.commit()
    assert _siblings(out) == []


def test_a_lock_dies_with_its_process(tmp_path):
    out = tmp_path / "run"
    code = "import os, sys; from mm_mujoco.runs.rundir import RunDir; RunDir(sys.argv[1]).__enter__(); os._exit(9)"  # noqa: E501
    assert subprocess.run([sys.executable, "-c", code, str(out)]).returncode == 9  # stage and lock left
    assert any(".staging-" in name for name in _siblings(out))
    with RunDir(out) as rd:  # takes the lock, removes the dead run's stage
        rd.path("summary.json").write_text("x")
        rd.path("scenario.yaml").write_text("x")
        rd.commit()
    assert _siblings(out) == [] and _tree(out) == {"scenario.yaml": "x", "summary.json": "x"}


def test_refusals_before_anything_is_written(tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("precious")
    stranger = tmp_path / "photos"
    stranger.mkdir()
    (stranger / "cat.jpg").write_text("meow")
    for target, message in [
        (a_file, "is an existing file"),
        (a_file / "run", "a parent path is an existing file"),
        (stranger, "not empty and not a run folder"),
    ]:
        with pytest.raises(RunDirError, match=message):
            RunDir(target).__enter__()
    assert a_file.read_text() == "precious" and _tree(stranger) == {"cat.jpg": "meow"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "photos"]


def _make_read_only(path):
    """chmod, and for root (whom chmod does not stop) the immutable flag; skip if neither holds."""
    path.chmod(0o555)
    probe = path / ".probe"
    try:
        probe.touch()
    except OSError:
        return lambda: path.chmod(0o755)
    probe.unlink()
    if subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode != 0:
        path.chmod(0o755)
        pytest.skip("cannot make a folder read-only here")
    return lambda: (subprocess.run(["chattr", "-i", str(path)]), path.chmod(0o755))


@pytest.mark.parametrize("where", ["folder", "parent"])
def test_a_read_only_output_folder_is_refused(tmp_path, where):
    parent = tmp_path / "p"
    parent.mkdir()
    out = parent / "run"
    if where == "folder":
        out.mkdir()
    undo = _make_read_only(out if where == "folder" else parent)
    try:
        with pytest.raises(RunDirError, match="not writable"):
            RunDir(out).__enter__()
    finally:
        undo()


def test_update_starts_from_the_run_and_publishes_the_additions_whole(tmp_path):
    out = _old_run(tmp_path / "run")
    with RunDir(out, update=True) as rd:
        write_atomic(rd.path("summary.json"), "updated")
        write_atomic(rd.path("video.mp4"), "frames")
        assert _tree(out)["summary.json"] == "old"
        rd.commit()
    tree = _tree(out)
    assert tree["summary.json"] == "updated" and tree["video.mp4"] == "frames" and tree["model.xml"] == "old"


def test_atomic_file_never_leaves_a_partial_file_under_the_final_name(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text("complete")
    with pytest.raises(KeyboardInterrupt), atomic_file(target) as tmp:
        tmp.write_text("half")
        raise KeyboardInterrupt
    assert target.read_text() == "complete" and sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
    with atomic_file(target) as tmp:
        assert tmp.suffix == ".json" and tmp.parent == tmp_path  # formats are inferred from it
        tmp.write_text("new")
    assert target.read_text() == "new" and sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
