"""A newcomer's commands: bundled configs by name from any folder (``mm-mujoco configs`` lists
them), honest usage lines, a run's wall time split into start-up and simulation, and the frame
limit the help states."""

from __future__ import annotations

import json
import re
import sys

import pytest

import mm_mujoco as mm
from mm_mujoco.cli import main
from mm_mujoco.config.load import bundled_config_dir, bundled_configs, find_config
from mm_mujoco.errors import ConfigError


def test_configs_lists_every_bundled_yaml_with_its_description(capsys):
    assert main(["configs"]) == 0
    out = capsys.readouterr().out
    root = bundled_config_dir()
    files = [*root.glob("*.yaml"), *root.glob("batch/*.yaml")]
    assert len(files) >= 10
    for path in files:
        name = path.relative_to(root).with_suffix("").as_posix()
        line = next(line for line in out.splitlines() if line.split()[:1] == [name])
        assert len(line.split(None, 1)[1]) >= 20, line  # a description from the leading comment
    assert bundled_configs()["obstacle_free"] == (
        "Table II robot, start and target with no obstacles: the controller arrives for every n."
    )


@pytest.mark.parametrize("name", ["obstacle_free", "obstacle_free.yaml", "configs/obstacle_free.yaml"])
def test_a_bundled_config_is_found_by_name_from_any_folder(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert find_config(name) == bundled_config_dir() / "obstacle_free.yaml"
    assert (
        mm.load_scenario(name).sim.t_max
        == mm.load_scenario(bundled_config_dir() / "obstacle_free.yaml").sim.t_max
    )


def test_a_file_in_the_current_folder_wins_over_the_bundled_one(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "configs").mkdir()
    mine = tmp_path / "configs" / "obstacle_free.yaml"
    mine.write_text("sim: {t_max: 7.0}\n")
    assert find_config("configs/obstacle_free.yaml") == mine.relative_to(tmp_path)
    assert mm.load_scenario("configs/obstacle_free.yaml").sim.t_max == 7.0


def test_an_unknown_name_says_where_the_names_are(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(
        ConfigError, match=r"^nosuch: no such config file, nor a bundled config .*mm-mujoco configs"
    ):
        find_config("nosuch")
    with pytest.raises(ConfigError, match="no such config file"):
        find_config("../configs/obstacle_free")  # a name never climbs out of the bundled folder


@pytest.mark.e2e
def test_run_takes_a_bundled_config_by_name_outside_the_checkout(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "obstacle_free", "--set", "sim.t_max=1.0", "--no-figures"]) == 0
    line = capsys.readouterr().out.strip()
    assert (tmp_path / "runs" / "obstacle_free-ode" / "summary.json").is_file()
    split = re.search(
        r"wall ([\d.]+) s \(start-up ([\d.]+) s: model, numba kernels; simulation ([\d.]+) s\)", line
    )
    assert split, line
    wall, startup, simulation = (float(v) for v in split.groups())
    assert abs(startup + simulation - wall) <= 0.011  # rounded to 0.01 s each
    summary = json.loads((tmp_path / "runs" / "obstacle_free-ode" / "summary.json").read_text())
    assert summary["startup_wall_s"] + summary["simulation_wall_s"] == pytest.approx(summary["wall_time_s"])


def test_optional_out_shows_as_optional_in_the_usage(capsys):
    for verb in ("run", "compare"):
        with pytest.raises(SystemExit):
            main([verb, "--help"])
        usage = capsys.readouterr().out
        assert "[--out DIR]" in usage and "(default runs/<config>-" in usage


def test_help_states_the_frame_limit_the_code_enforces(capsys):
    from mm_mujoco.render import video as render
    from mm_mujoco.render.options import MAX_FRAMES, check_frame_count

    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert f"at most {MAX_FRAMES} frames" in " ".join(capsys.readouterr().out.split())
    options = render.video_options(fps=30, speed=1.0)
    assert check_frame_count(options, (MAX_FRAMES - 1) / 30) == MAX_FRAMES  # the limit itself passes
    with pytest.raises(mm.errors.RenderError, match=f"at most {MAX_FRAMES}"):
        check_frame_count(options, MAX_FRAMES / 30)


_COMPILES = """
import sys
from numba.core.registry import CPUDispatcher
import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.ode import backend as ode

def signatures():
    return {f"{name}.{attr}": len(value.signatures) for name, module in list(sys.modules.items())
            if name.startswith("mm_mujoco") for attr, value in vars(module).items()
            if isinstance(value, CPUDispatcher)}

backend = sys.argv[1]
scenario = mm.load_scenario("obstacle_free", overrides=[("sim.t_max", 0.5)])
seen = []
warm = ode._warm_up
ode._warm_up = lambda *a: (warm(*a), seen.append(signatures()))
progress = None if backend == "ode" else (lambda t: seen.append(signatures()) if not seen else None)
run = api.simulate(scenario, backend, progress=progress)
grown = {k: (seen[0].get(k, 0), v) for k, v in signatures().items() if v > seen[0].get(k, 0)}
print(len(seen[0]), sum(seen[0].values()), run.startup_wall_s > 0, run.simulation_wall_s > 0, grown)
"""


@pytest.mark.parametrize("backend", ["ode", "mujoco"])
def test_the_simulation_compiles_nothing_the_start_up_did_not(backend):
    """Numba's compilation (or its cache loads) is start-up time: in a fresh interpreter, every
    kernel a run calls has its signatures once the start-up ends (the ODE's warm-up; MuJoCo's
    first return from its loop, where it makes its first progress call)."""
    import os
    import subprocess

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, "-c", _COMPILES, backend], capture_output=True, text=True, env=env,
                         timeout=600, check=True).stdout.split(maxsplit=4)  # fmt: skip
    dispatchers, compiled, startup, simulation, grown = out
    assert int(dispatchers) >= 5 and int(compiled) >= 3  # the kernels exist and the start-up made some
    assert startup == simulation == "True"
    assert grown.strip() == "{}", f"compiled during the simulation: {grown}"


def test_a_runs_progress_ends_with_the_simulation_then_says_the_figures_start(tmp_path):
    import io

    from mm_mujoco.api import execute
    from mm_mujoco.runs.progress import Progress

    lines = io.StringIO()
    progress = Progress("ode", 1.0, "sim s", stream=lines, bar=False, every_s=0.0, bound=True)
    execute(
        mm.load_scenario("obstacle_free", overrides=[("sim.t_max", 1.0)]), tmp_path / "run", progress=progress
    )
    text = lines.getvalue().splitlines()
    assert re.fullmatch(r"ode: timeout at t = 1\.0 s \(\d+ s\)", text[-2]), text[
        -2
    ]  # closed with the simulation
    assert text[-1] == "ode: drawing the figures"
