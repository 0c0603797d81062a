"""Every bad input: one line, exit 2, nothing written.

Each case runs the command (in-process through ``cli.main``, in a fresh process where the
environment matters) inside an empty folder and checks that folder afterwards: nothing may
appear in it but the inputs the test made.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import mm_mujoco as mm
from mm_mujoco.cli import main
from mm_mujoco.config import random_layout
from mm_mujoco.config.load import parse_override
from mm_mujoco.errors import ConfigError, PlacementError

FREE = str(Path(__file__).resolve().parents[2] / "configs" / "obstacle_free.yaml")


class _Result:
    def __init__(self, returncode, stderr):
        self.returncode, self.stderr = returncode, stderr


@pytest.fixture
def cli(tmp_path, monkeypatch, capsys):
    """``mm-mujoco ARGS`` in-process, run in tmp_path; the exit status and stderr."""
    monkeypatch.chdir(tmp_path)

    def run(*args):
        capsys.readouterr()
        try:
            status = main(list(args))
        except SystemExit as exc:  # argparse
            status = exc.code
        return _Result(status, capsys.readouterr().err)

    return run


def _cli(*args, cwd, env=None):
    return subprocess.run([sys.executable, "-m", "mm_mujoco", *args], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, **(env or {})}, timeout=300)  # fmt: skip


def _one_line_exit_2(result, fragment):
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stderr
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in result.stderr, result.stderr


def _listing(folder):
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))


def _deep_config(path, levels=5000):
    path.write_text("sim:\n" + "- " * levels + "1\n")
    return path.name


def _ellipse_set(axes):
    return f"obstacles.ellipses=[{{center: [20, 20], axes: [{axes}, {axes}], angle: 0}}]"


BAD_RUNS = {
    "control_every NaN": (["--set", "mujoco.control_every=.nan"], "mujoco.control_every: expected an integer, got nan"),
    "control_every inf": (["--set", "mujoco.control_every=.inf"], "mujoco.control_every: expected an integer, got inf"),
    "control_every 1e308": (["--set", "mujoco.control_every=1e308"], "mujoco.control_every: must be <="),
    "random_seed NaN": ([FREE, "--set", "source.random_seed=.nan"], "source.random_seed: expected an integer"),
    "random_seed 1e308": ([FREE, "--set", "source.random_seed=1e308"], "source.random_seed: must be <="),
    "links too small for MuJoCo": (
        [FREE, "--backend", "mujoco", "--set", "robot.links=[1e-9, 0.8, 0.8]", "--set", "sim.t_max=1"],
        "model: MuJoCo cannot compile the scenario: fromto points too close in geom (element 'link1')",
    ),
    "ellipse too small for MuJoCo": (
        [FREE, "--backend", "mujoco", "--set", _ellipse_set("1e-12"), "--set", "sim.t_max=1"],
        "model: MuJoCo cannot compile the scenario",
    ),
    "100 000 random ellipses": (["--set", "obstacles.random.ellipses=100000"], "obstacles.random.ellipses: must be <= 1000"),
    "list item of a default list": ([FREE, "--set", "robot.links.7=1"], "robot.links.7: no list item 7"),
    "video speed 1e-300": (
        ["--backend", "mujoco", "--video", "--speed", "1e-300"], "--speed: 1e-300 sim s per video s"
    ),
}  # fmt: skip


@pytest.mark.e2e
@pytest.mark.parametrize("case", sorted(BAD_RUNS))
def test_bad_run_input_is_one_line_exit_2_and_writes_nothing(tmp_path, cli, case):
    args, fragment = BAD_RUNS[case]
    _one_line_exit_2(cli("run", *args, "--out", "out"), fragment)
    assert _listing(tmp_path) == []


@pytest.mark.e2e
def test_a_config_nested_5000_levels_is_one_line_exit_2(tmp_path, cli):
    name = _deep_config(tmp_path / "deep.yaml")
    _one_line_exit_2(cli("run", name, "--out", "out"), "nesting deeper than 64 levels")
    assert _listing(tmp_path) == [name]


@pytest.mark.e2e
@pytest.mark.parametrize("kind", ["directory", "fifo"])
def test_a_directory_or_fifo_given_as_config_is_named_as_such(tmp_path, cli, kind):
    path = tmp_path / "cfg.yaml"
    path.mkdir() if kind == "directory" else os.mkfifo(path)
    fragment = "is a directory" if kind == "directory" else "not a regular file"
    _one_line_exit_2(cli("run", "cfg.yaml", "--out", "out"), fragment)
    assert _listing(tmp_path) == ["cfg.yaml"]


@pytest.mark.e2e
@pytest.mark.skipif(os.geteuid() == 0, reason="root reads a chmod 000 file (the reader is tested in test_yaml_io)")
def test_an_unreadable_config_is_one_line_exit_2(tmp_path):
    path = tmp_path / "cfg.yaml"
    path.write_text("sim: {t_max: 1}\n")
    path.chmod(0)
    _one_line_exit_2(_cli("run", "cfg.yaml", "--out", "out", cwd=tmp_path), "cannot read the config file")


@pytest.mark.e2e
def test_a_duplicate_key_names_the_key_and_line(tmp_path, cli):
    (tmp_path / "c.yaml").write_text("sim:\n  t_max: 1\n  t_max: 2\n")
    _one_line_exit_2(cli("run", "c.yaml", "--out", "out"), "duplicate key 't_max' at line 3")
    assert _listing(tmp_path) == ["c.yaml"]


@pytest.mark.e2e
@pytest.mark.parametrize(
    "args, fragment",
    [
        (["run", "--set", "sim.t_max=1", "--out", "afile"], "afile: is an existing file, not a run folder"),
        (["run", "--set", "sim.t_max=1", "--out", "afile/run"], "a parent path is an existing file"),
        (["model", "-o", "afile/m.xml"], "-o afile/m.xml: cannot create its folder (a parent path is a file)"),
        (["model", "-o", "."], "is a folder; give a FILE.xml"),
        (["model", FREE, "-o", "m.xml", "--set", "robot.links=[1e-9, 0.8, 0.8]"], "MuJoCo cannot compile"),
    ],
)
def test_an_output_that_cannot_be_a_run_folder_or_file_is_refused(tmp_path, cli, args, fragment):
    (tmp_path / "afile").write_text("precious")
    _one_line_exit_2(cli(*args), fragment)
    assert _listing(tmp_path) == ["afile"] and (tmp_path / "afile").read_text() == "precious"


@pytest.mark.e2e
@pytest.mark.parametrize(
    "args, fragment",
    [
        (["run", "--backend", "nope"], "mm-mujoco run: error: argument --backend: invalid choice: 'nope'"),
        (["run", "--bogus"], "mm-mujoco: error: unrecognized arguments: --bogus"),
        (["frobnicate"], "mm-mujoco: error: argument VERB: invalid choice: 'frobnicate'"),
        (["model"], "mm-mujoco model: error: the following arguments are required: -o/--output"),
    ],
)
def test_argparse_errors_are_one_line_with_the_usage_hint(cli, args, fragment):
    result = cli(*args)
    _one_line_exit_2(result, fragment)
    assert result.stderr.strip().endswith("--help)")


@pytest.mark.e2e
def test_an_unknown_mujoco_gl_does_not_matter_to_a_run_without_video(tmp_path):
    env = {"MUJOCO_GL": "nonsense"}
    ok = _cli("run", FREE, "--backend", "mujoco", "--set", "sim.t_max=0.2", "--no-figures", "--out", "a",
              cwd=tmp_path, env=env)  # fmt: skip
    assert ok.returncode == 0, ok.stderr
    video = _cli("run", FREE, "--backend", "mujoco", "--video", "--set", "sim.t_max=0.2", "--out", "v",
                 cwd=tmp_path, env=env)  # fmt: skip
    _one_line_exit_2(video, "MUJOCO_GL: 'nonsense' cannot render headless")
    assert not (tmp_path / "v").exists()


def test_set_a_list_item_on_a_config_without_that_list_indexes_the_default(tmp_path):
    (tmp_path / "c.yaml").write_text("robot:\n  platform: {length: 1.8}\n")
    scenario = mm.load_scenario(tmp_path / "c.yaml", overrides=[parse_override("robot.links.0=0.5")])
    assert scenario.links.tolist() == [0.5, 0.8, 0.8]


def test_a_random_layout_has_one_budget_of_placement_attempts(paper_scenario, monkeypatch):
    monkeypatch.setattr(random_layout, "MAX_PLACEMENT_ATTEMPTS", 500)
    block = {"seed": 0, "ellipses": 1, "rods": 0, "margin": 100.0, "max_attempts": 10**9}
    with pytest.raises(PlacementError, match="used all 500 placement attempts"):
        random_layout.draw_layout(block, paper_scenario)
    with pytest.raises(ConfigError, match="ellipses: must be <= 1000"):
        random_layout.draw_layout({"ellipses": 100_000}, paper_scenario)
