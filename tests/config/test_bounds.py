"""Every input's work is bounded before it is allocated: one ConfigError line naming the key.

The inputs that used to allocate gigabytes (a fine planning grid, a huge workspace, a tiny
waypoint spacing, a recording sized from ``sim.t_max``) run in one fresh process whose address
space is limited (:data:`LIMIT_BYTES`), each case under an alarm: code that allocated before it
checked fails there with a MemoryError or a timeout, never by taking this machine's memory.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.batch import run_batch
from mm_mujoco.cli import main
from mm_mujoco.config import bounds
from mm_mujoco.errors import ConfigError
from mm_mujoco.guidance import planner
from mm_mujoco.sim import loop as mujoco_loop

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
GUIDED = str(CONFIGS / "paper_guided.yaml")
FREE = str(CONFIGS / "obstacle_free.yaml")
LIMIT_BYTES = 3 * 2**30  # address space of the bounded process (numba, MuJoCo and scipy loaded: ~1.2 GB)
PEAK_BYTES = 64 * 2**20  # what refusing a case may allocate (tracemalloc)
CASE_ALARM_S = 60

_ELLIPSE = {"center": [25.0, 25.0], "axes": [0.1, 0.1], "angle": 0.0}

# case -> (config, overrides, the call, the key the message must name)
CASES = {
    "grid 0.001": (GUIDED, {"guidance.grid": 0.001}, "load", "guidance.grid"),
    "grid 0.005": (GUIDED, {"guidance.grid": 0.005}, "load", "guidance.grid"),
    "workspace 1e5 m": (
        GUIDED,
        {
            "workspace.width": 1e5,
            "workspace.height": 1e5,
            "obstacles.random.ellipses": 0,
            "obstacles.random.rods": 0,
        },
        "load",
        "guidance.grid",
    ),
    "spacing 1e-6": (GUIDED, {"guidance.spacing": 1e-6}, "load", "guidance.spacing"),
    "model plans no route, but bounds it": (GUIDED, {"guidance.grid": 0.001}, "model", "guidance.grid"),
    "batch validation": (GUIDED, {"guidance.grid": 0.001}, "batch", "sweep.guidance.grid"),
    "clearance grid 0.001": (GUIDED, {}, "clearance", "guidance.grid"),
    "t_max 1e300": (FREE, {"sim.t_max": 1e300}, "load", "sim.t_max"),
    "t_max 1e6 (5e7 samples)": (FREE, {"sim.t_max": 1e6}, "load", "sim.t_max"),
    "output_dt 1e-9 (6e11 samples)": (
        FREE,
        {"sim.output_dt": 1e-9, "mujoco.timestep": 1e-9},
        "load",
        "sim.t_max",
    ),
    "timestep 1e-300": (FREE, {"mujoco.timestep": 1e-300, "sim.output_dt": 1e-300}, "load", "sim.t_max"),
    "output_dt 1e300": (FREE, {"sim.output_dt": 1e300}, "load", "sim.output_dt"),
    "1001 explicit ellipses": (FREE, {"obstacles.ellipses": [_ELLIPSE] * 1001}, "load", "obstacles.ellipses"),
    "1001 explicit rods": (
        FREE,
        {"obstacles.rods": [{"start": [20.0, 20.0], "end": [20.0, 21.0]}] * 1001},
        "load",
        "obstacles.rods",
    ),
    "990 explicit + 20 random ellipses": (
        str(CONFIGS / "paper_3mm.yaml"),
        {"obstacles.ellipses": [_ELLIPSE] * 990},
        "load",
        "obstacles.random.ellipses",
    ),
    "101 links": (FREE, {"robot.links": [0.8] * 101}, "load", "robot.links"),
    "10001 recorded waypoints": (
        GUIDED,
        {"guidance.waypoints": [[25.0, 25.0]] * 10_000 + [[49.0, 45.0]]},
        "load",
        "guidance.waypoints",
    ),
}

_SCRIPT = r"""
import json, signal, sys, tracemalloc

import mm_mujoco as mm
from mm_mujoco.batch.spec import expand, load_batch, validate
from mm_mujoco.cli import main
from mm_mujoco.guidance import planner

def call(config, overrides, how, out):
    pairs = list(overrides.items())
    if how == "load":
        mm.load_scenario(config, overrides=pairs)
    elif how == "clearance":
        planner.clearance(mm.load_scenario(config), 0.001)
    elif how == "batch":
        spec = load_batch({"base": config, "sweep": {k: [v] for k, v in pairs}})
        validate(spec, expand(spec, out))
    elif how == "model":
        args = ["model", config, "-o", out + "/model.xml"]
        for key, value in pairs:
            args += ["--set", f"{key}={json.dumps(value)}"]
        status = main(args)
        if status != 0:
            raise mm.ConfigError(f"exit {status}")  # the message went to stderr: the caller reads it

def timeout(*_):
    raise TimeoutError("over the case's alarm")

signal.signal(signal.SIGALRM, timeout)
cases, alarm, out = json.loads(sys.stdin.read()), int(sys.argv[1]), sys.argv[2]
mm.load_scenario(cases[next(iter(cases))][0])  # imports and compiled kernels out of the peaks
for name, (config, overrides, how, _) in cases.items():
    tracemalloc.start()
    signal.alarm(alarm)
    try:
        call(config, overrides, how, out)
        kind, message = "ok", ""
    except BaseException as exc:
        kind, message = type(exc).__name__, str(exc)
    finally:
        signal.alarm(0)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(json.dumps({"case": name, "kind": kind, "message": message, "peak": peak}), flush=True)
"""


def _limit_address_space():
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT_BYTES, LIMIT_BYTES))


def bounded_python(
    script: str, *args: str, stdin: str = "", timeout: float = 600
) -> subprocess.CompletedProcess:
    """``python -c script args`` in a fresh process limited to :data:`LIMIT_BYTES` of address space."""
    return subprocess.run(
        [sys.executable, "-c", script, *args],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=timeout,
        preexec_fn=_limit_address_space,
        env={**os.environ, "NUMBA_NUM_THREADS": "1"},
    )


@pytest.fixture(scope="module")
def refused(tmp_path_factory):
    """Each case's outcome in the bounded process: case -> {kind, message, peak}."""
    out = tmp_path_factory.mktemp("bounded")
    done = bounded_python(_SCRIPT, str(CASE_ALARM_S), str(out), stdin=json.dumps(CASES))
    rows = [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    results = {row["case"]: row for row in rows}
    results["_stderr"] = done.stderr
    return results


@pytest.mark.parametrize("case", sorted(CASES))
def test_an_input_past_a_bound_is_refused_before_its_work_is_allocated(refused, case, capfd):
    key = CASES[case][3]
    assert case in refused, refused["_stderr"][-2000:]
    row = refused[case]
    message = row["message"]
    if CASES[case][2] == "model":  # main() printed the line: the exit status and the key are checked
        message = row["message"] + " " + refused["_stderr"]
        assert row["message"] == "exit 2", row
    else:
        assert row["kind"] in ("ConfigError", "NoRouteError"), row
        assert len(message.splitlines()) == 1, message
    assert key in message, row
    assert row["peak"] < PEAK_BYTES, f"{case}: {row['peak'] / 2**20:.1f} MiB allocated before refusing"


def test_the_bundled_configs_are_inside_every_bound():
    for path in sorted(CONFIGS.glob("*.yaml")):
        scenario = mm.load_scenario(path)
        assert scenario.sim.t_max / scenario.sim.output_dt <= bounds.MAX_SAMPLES / 50, path
        if scenario.guidance.mode == "route":
            nx, ny = planner.grid_cells(scenario.workspace, scenario.guidance.grid)
            assert nx * ny <= planner.MAX_CELLS / 20, path
            assert len(scenario.guidance.waypoints) <= planner.MAX_WAYPOINTS / 100, path


def test_a_route_longer_than_its_straight_line_is_counted_before_its_waypoints():
    # straight line 10 m, the path 100 m: the plan-time check sees 10 / 0.005 = 2000, resample 20 000
    path = np.array([[0.0, 0.0], [0.0, 45.0], [10.0, 45.0], [10.0, 0.0]])
    with pytest.raises(ConfigError, match=r"^guidance.spacing: 0.005 m along the planned route \(100 m\)"):
        planner.resample(path, 0.005)
    assert len(planner.resample(path, 0.02)) == 5000  # 100 / 0.02, the end point included


def test_mm_mujoco_model_plans_no_route(tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("planned a route the model does not use")

    monkeypatch.setattr("mm_mujoco.guidance.modes.plan_route", refuse)
    assert main(["model", GUIDED, "-o", str(tmp_path / "m.xml")]) == 0
    assert (tmp_path / "m.xml").stat().st_size > 0


@pytest.mark.parametrize("workers", [0, 257, 10_000, True, 2.0])
def test_batch_workers_are_capped_like_render_workers(tmp_path, workers):
    # checked before the batch file is read: a missing file still says what is wrong with --workers
    with pytest.raises(ConfigError, match=r"^workers: .* is not a whole number of processes in 1\.\.256$"):
        run_batch(tmp_path / "missing.yaml", tmp_path / "out", workers=workers, progress=False)


@pytest.mark.parametrize("workers", [0, 257, 10_000])
def test_tune_workers_are_capped_like_batch_workers(tmp_path, workers):
    pytest.importorskip("optuna")
    from mm_mujoco.tune import run_tune

    with pytest.raises(ConfigError, match=r"^workers: .* is not a whole number of processes in 1\.\.256$"):
        run_tune(tmp_path / "missing.yaml", tmp_path / "out", workers=workers)
    assert not (tmp_path / "out").exists()


def test_batch_workers_10000_is_one_line_exit_2(tmp_path, capsys):
    status = main(
        ["batch", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "out"), "--workers", "10000"]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert (
        status == 2 and len(err) == 1 and "--workers: 10000 is not a whole number of processes" in err[0]
    ), err
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- the MuJoCo recording
_RECORDING_SCRIPT = r"""
import sys, tracemalloc
import mm_mujoco as mm
from mm_mujoco.sim.loop import ClosedLoop

scenario = mm.load_scenario(sys.argv[1], overrides=[("sim.t_max", 1e5)])  # 5e6 samples at most
ClosedLoop(mm.load_scenario(sys.argv[1]), "wheeled")  # the compiled kernels out of the peak
tracemalloc.start()
loop = ClosedLoop(scenario, "wheeled")
loop.advance(500)
print(tracemalloc.get_traced_memory()[1], loop.samples, loop.recording.t.size)
"""


def test_a_long_t_max_allocates_the_recording_as_the_run_records_it():
    done = bounded_python(_RECORDING_SCRIPT, FREE, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    peak, samples, rows = (int(v) for v in done.stdout.split())
    assert samples == 51 and rows < 10_000  # 500 steps of 2 ms, a sample every 20 ms
    assert peak < PEAK_BYTES, f"{peak / 2**20:.1f} MiB for 51 samples of a t_max of 1e5 s"


def _short_guided(platform):
    return mm.load_scenario(GUIDED, overrides=[("sim.t_max", 4.0), ("mujoco.platform", platform)])


@pytest.mark.parametrize("platform", ["ideal", "wheeled"])
def test_a_recording_grown_in_chunks_is_bit_identical_to_one_allocated_up_front(platform, monkeypatch):
    from mm_mujoco.sim.backend import simulate

    scenario = _short_guided(platform)
    monkeypatch.setattr(mujoco_loop, "INITIAL_SAMPLES", 10**7)  # one allocation for the whole run
    whole = simulate(scenario)
    monkeypatch.setattr(mujoco_loop, "INITIAL_SAMPLES", 3)  # grown 3 → 6 → … while it records
    grown = simulate(scenario)
    assert whole.t.size == grown.t.size > 24  # the recording had to grow 4 times at least
    assert (whole.outcome, whole.message) == (grown.outcome, grown.message)
    for name in ("t", "state", "u", "L", "Ldot"):
        assert np.array_equal(getattr(whole, name), getattr(grown, name)), name
    for name, array in whole.recording.arrays().items():
        assert np.array_equal(array, grown.recording.arrays()[name]), name
    assert whole.recording.physics_steps == grown.recording.physics_steps
