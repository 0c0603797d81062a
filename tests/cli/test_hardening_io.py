"""No folder is overwritten that is not the command's own, and bad input or an I/O fault ends in
exit 2 with one line naming the file or key: folder names too long for their hidden siblings,
read-only destinations, damaged run folders, strings where numbers belong, NumPy integers, and
non-finite actions on every environment backend."""

from __future__ import annotations

import errno
import fcntl
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.batch import run_batch
from mm_mujoco.cli import main
from mm_mujoco.env import MobileManipulatorEnv
from mm_mujoco.errors import ConfigError
from mm_mujoco.runs.rundir import max_folder_name, temporary_name

BATCH = "base: {sim: {t_max: 0.2}}\nsweep: {gains.delta: [100.0]}\nrun: {backend: ode}\n"
QUICK = ["--set", "sim.t_max=0.1", "--no-figures"]


def tree(folder: Path) -> dict[str, bytes]:
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def one_error_line(capsys, verb: str) -> str:
    """The command's stderr: exactly one line, an error (not an internal error) of ``verb``."""
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"mm-mujoco {verb}: error: "), err
    return err


@pytest.fixture
def batch_file(tmp_path):
    path = tmp_path / "b.yaml"
    path.write_text(BATCH)
    return path


@pytest.fixture(scope="module")
def ode_run(tmp_path_factory):
    from mm_mujoco.api import execute

    out = tmp_path_factory.mktemp("ode") / "run"
    execute(mm.load_scenario(overrides=[("sim.t_max", 0.2)]), out, backend="ode", figures=False)
    return out


# ---------------------------------------------------------------------------------------------
# a batch writes only into a new, empty or batch folder
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "files, kind",
    [
        ({"scenario.yaml": "robot: {}", "summary.json": "{}", "trajectory.npz": "x"}, "run folder"),
        ({"scenario.yaml": "robot: {}", "fidelity.json": "{}", "fidelity.md": "# report"}, "comparison"),
        ({"thesis.tex": "precious", "photos/cat.jpg": "meow"}, "unrelated files"),
    ],
)
def test_a_batch_refuses_a_folder_that_is_not_a_batch_folder(tmp_path, batch_file, capsys, files, kind):
    out = tmp_path / "out"
    for name, text in files.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text(text)
    before = tree(out)
    assert main(["batch", str(batch_file), "--out", str(out), "--workers", "1"]) == 2
    err = one_error_line(capsys, "batch")
    assert f"{out}: not empty and not a batch folder (no batch.json)" in err, kind
    assert tree(out) == before and sorted(p.name for p in out.iterdir()) == sorted(
        {n.split("/")[0] for n in files}
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.yaml", "out"]  # no lock or stage left


def test_a_batch_is_refused_while_a_run_holds_its_folder(tmp_path, batch_file, capsys):
    out = tmp_path / "out"
    with (tmp_path / ".out.lock").open("w") as fh:  # the lock a run or comparison into out holds
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert main(["batch", str(batch_file), "--out", str(out), "--workers", "1"]) == 2
    assert "is in use by another" in one_error_line(capsys, "batch")
    assert not out.exists()


def test_a_batch_folder_is_resumed_and_a_run_into_it_refused(tmp_path, capsys):
    out = tmp_path / "b"
    out.mkdir()  # an empty folder is new
    spec = {"base": {"sim": {"t_max": 0.2}}, "sweep": {"gains.delta": [100.0]}, "run": {"backend": "ode"}}
    assert run_batch(spec, out, workers=1, progress=False).executed == 1
    assert run_batch(spec, out, workers=1, progress=False).skipped == 1
    assert main(["run", *QUICK, "--out", str(out)]) == 2
    assert "not empty and not a run folder" in one_error_line(capsys, "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]


# ---------------------------------------------------------------------------------------------
# folder and file names too long for the hidden names beside them
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("verb", ["run", "compare", "batch"])
def test_an_output_folder_name_too_long_for_its_staging_sibling_is_refused(
    tmp_path, batch_file, capsys, verb
):
    out = tmp_path / ("a" * 235)
    args = {
        "run": ["run", *QUICK],
        "compare": ["compare", "--set", "sim.t_max=0.1", "--platform", "ideal"],
        "batch": ["batch", str(batch_file), "--workers", "1"],
    }[verb]
    assert main([*args, "--out", str(out)]) == 2
    limit = max_folder_name(tmp_path)
    assert f"the folder name is 235 bytes long; at most {limit} here" in one_error_line(capsys, verb)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.yaml"]


def test_a_folder_name_at_the_limit_is_taken(tmp_path, capsys):
    out = tmp_path / ("a" * max_folder_name(tmp_path))
    assert main(["run", *QUICK, "--out", str(out)]) == 0
    assert (out / "summary.json").is_file() and sorted(p.name for p in tmp_path.iterdir()) == [out.name]


def test_a_long_file_name_gets_a_temporary_that_fits(tmp_path, capsys):
    target = tmp_path / ("m" * 245 + ".xml")
    tmp = temporary_name(target)
    assert len(tmp.name.encode()) <= 255 and tmp.suffix == ".xml" and tmp.name.startswith(".mmm")
    assert main(["model", "-o", str(target)]) == 0
    assert target.read_text().startswith("<mujoco") and sorted(p.name for p in tmp_path.iterdir()) == [
        target.name
    ]
    assert main(["model", "-o", str(tmp_path / ("m" * 300 + ".xml"))]) == 2
    assert "File name too long" in one_error_line(capsys, "model")


# ---------------------------------------------------------------------------------------------
# read-only destinations
# ---------------------------------------------------------------------------------------------


def _make_read_only(path: Path):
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


@pytest.mark.parametrize(
    "where", ["batch into a read-only folder", "batch inside one", "model -o inside one"]
)
def test_a_read_only_destination_is_one_line_and_exit_2(tmp_path, batch_file, capsys, where):
    folder = tmp_path / "ro"
    folder.mkdir()
    batch = ["batch", str(batch_file), "--workers", "1", "--out"]
    args = {
        "batch into a read-only folder": [*batch, str(folder)],
        "batch inside one": [*batch, str(folder / "b")],
        "model -o inside one": ["model", "-o", str(folder / "m.xml")],
    }[where]
    undo = _make_read_only(folder)
    try:
        assert main(args) == 2
    finally:
        undo()
    assert "writ" in one_error_line(capsys, args[0])  # "not writable", "cannot write"
    assert list(folder.iterdir()) == []


@pytest.mark.parametrize("verb", ["model", "batch"])
def test_a_read_only_file_system_met_while_writing_is_one_line_and_exit_2(
    tmp_path, batch_file, capsys, monkeypatch, verb
):
    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system", str(args[0]))

    if verb == "model":
        monkeypatch.setattr("mm_mujoco.sim.backend.write_atomic", read_only)
        args = ["model", "-o", str(tmp_path / "m.xml")]
    else:
        monkeypatch.setattr("mm_mujoco.batch.runner.write_json", read_only)
        args = ["batch", str(batch_file), "--out", str(tmp_path / "b"), "--workers", "1"]
    assert main(args) == 2
    assert "Read-only file system" in one_error_line(capsys, verb)


# ---------------------------------------------------------------------------------------------
# a damaged run folder
# ---------------------------------------------------------------------------------------------


def _tear(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


@pytest.mark.parametrize(
    "name, damage",
    [
        ("trajectory.npz", _tear),
        ("summary.json", _tear),
        ("summary.json", lambda p: p.write_text("[]")),
        ("trajectory.npz", lambda p: np.savez(p, t=np.zeros(2))),
    ],
    ids=["truncated npz", "torn json", "json not an object", "npz without the arrays"],
)
def test_render_names_the_damaged_file_of_a_run_folder(tmp_path, ode_run, capsys, name, damage):
    run = tmp_path / "run"
    shutil.copytree(ode_run, run)
    damage(run / name)
    assert main(["render", str(run), "--size", "64x48"]) == 2
    assert f"{run / name}: damaged (" in one_error_line(capsys, "render")
    with pytest.raises(mm.MmError, match=f"{name}: damaged"):
        mm.load_run(run)


# ---------------------------------------------------------------------------------------------
# types: numbers are numbers (NumPy's too), waypoints are a list
# ---------------------------------------------------------------------------------------------


def test_a_quoted_number_is_refused_naming_the_key(capsys):
    assert main(["run", "--set", "guidance.grid='0.5'", *QUICK, "--out", "/nonexistent/never"]) == 2
    assert one_error_line(capsys, "run").endswith("guidance.grid: expected a number, got '0.5'")
    with pytest.raises(ConfigError, match=r"gains\.delta: expected a number, got '100'"):
        mm.load_scenario(overrides=[("gains.delta", "100")])
    with pytest.raises(ConfigError, match=r"sim\.t_max: expected a number"):
        mm.load_scenario({"sim": {"t_max": "1e3"}})


def test_a_quoted_number_in_a_sweep_is_refused_naming_the_axis(tmp_path):
    spec = {"base": {"sim": {"t_max": 0.2}}, "sweep": {"guidance.grid": [0.5, "0.5"]}}
    with pytest.raises(ConfigError, match=r"sweep\.guidance\.grid.*'0\.5'"):
        run_batch(spec, tmp_path / "b", workers=1, progress=False)
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize("value", [{}, 0, False, "", "none"])
def test_waypoints_that_are_not_a_list_are_refused(value):
    with pytest.raises(ConfigError, match=r"guidance\.waypoints: expected a list of \[x, y\]"):
        mm.load_scenario(overrides=[("guidance.mode", "route"), ("guidance.waypoints", value)])


def test_numpy_numbers_are_numbers():
    env = MobileManipulatorEnv(None, backend="ode", seed=np.int64(4))
    assert env.scenario == mm.load_scenario(None, seed=4)
    numpy = mm.load_scenario(
        overrides=[("gains.delta", np.float32(250.0)), ("obstacles.random.seed", np.uint8(4))]
    )
    assert numpy == mm.load_scenario(overrides=[("gains.delta", 250.0)], seed=4)
    for bad in (np.bool_(True), True):
        with pytest.raises(ConfigError, match="expected an integer"):
            mm.load_scenario(seed=bad)


# ---------------------------------------------------------------------------------------------
# non-finite actions, on every backend
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "backend, platform", [("ode", "wheeled"), ("mujoco", "ideal"), ("mujoco", "wheeled")]
)
def test_a_non_finite_action_is_refused_naming_it_and_never_clipped(backend, platform):
    env = MobileManipulatorEnv({"sim": {"t_max": 0.1}}, backend=backend, platform=platform)
    env.reset()
    zero = np.zeros(env.action_spec().shape)
    env.step(zero)
    t, state = env.t, env.state
    for i, bad in ((0, np.nan), (1, np.inf), (len(zero) - 1, -np.inf)):
        action = zero.copy()
        action[i] = bad
        with pytest.raises(ValueError, match=rf"action: {env.u_names[i]} \(entry {i}\) is -?(nan|inf)"):
            env.step(action)
        assert env.t == t and np.array_equal(env.state, state) and env.clipped_steps == 0
    step = env.step(zero)  # the episode goes on from where it was
    assert step.mid() and env.t > t and env.outcome is None
    with pytest.raises(ValueError, match="action: expected"):
        env.step(["fast"] * len(zero))
