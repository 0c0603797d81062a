"""Default settings keep today's behaviour: every bundled run against a stored reference.

Portable (any machine): the outcome, ``t_final`` within T_TOL and the state at every STRIDE-th
sample within STATE_TOL of ``tests/data/bundled_runs.npz``. The tolerances separate rounding from a
change, measured on this project's machine (x86-64, AVX-512) for each bundled run by how far the
state moves (max over all samples and coordinates, m, rad, m/s, rad/s):

============================  =========================  ========================
run                           1-ulp change of x(0)        real change δ·(1 + 1e-6)
============================  =========================  ========================
ODE paper_3mm                 2.8e-7                      6.5e-5
ODE obstacle_free             4.1e-7                      1.7e-5
ODE five_link                 1.8e-7                      2.7e-5
MuJoCo paper_3mm, wheeled     2.7e-6                      6.2e-5
MuJoCo paper_3mm, ideal       1.3e-13                     6.5e-5
============================  =========================  ========================

(1 ulp: every initial coordinate, or x alone, moved to the next float.) LSODA's trajectory is
exact only to ~rtol (1e-8 × its size): any rounding that changes its step sequence moves the state
by that much, and no more, so another CPU's rounding is of the ulp column's size. STATE_TOL sits
between the columns, by backend, with a margin of about 5 on each side (ODE 3e-6: 7x the largest
rounding, 1/5.7 of the smallest change; MuJoCo 1.2e-5: 4.4x the wheeled rounding and 1/5.2 of its
change). ``t_final`` is no such separator in the ODE: a speed grazing sim.speed_tol near the
target makes the moment ``reached`` holds jump, by up to 0.30 s for a 1-ulp change (obstacle_free;
MuJoCo: 0), 0.03-0.20 s for the real one; T_TOL only catches a run that ends elsewhere in time.

Bit for bit: where the machine fingerprint (CPU model and flags, Python, numpy, scipy, mujoco,
numba: :func:`mm_mujoco.runs.provenance.machine_fingerprint`) is the one the reference was recorded
on, the sha256 of each full ``state`` array must match too; elsewhere that test skips and says
what differs. Re-record (only for an intended change of behaviour, said in the commit) with
``PYTHONPATH=. python tests/test_bundled_runs.py``; ``tools/bundled_sensitivity.py`` measures the
table above.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.config.load import bundled_config_path
from mm_mujoco.runs.provenance import machine_fingerprint

DATA = Path(__file__).parent / "data"
REFERENCE_NPZ, REFERENCE_JSON = DATA / "bundled_runs.npz", DATA / "bundled_runs.json"
STRIDE = 20  # compare every 20th sample (0.4 s at output_dt 0.02 s) and the last one
CASES = {  # name: (backend, config, MuJoCo platform)
    "ode-paper_3mm": ("ode", "paper_3mm", None),
    "ode-obstacle_free": ("ode", "obstacle_free", None),
    "ode-five_link": ("ode", "five_link", None),
    "mujoco-wheeled": ("mujoco", "paper_3mm", "wheeled"),  # full run: both reach near t = 95 s
    "mujoco-ideal": ("mujoco", "paper_3mm", "ideal"),
}
STATE_TOL = {"ode": 3e-6, "mujoco": 1.2e-5}  # by backend (module doc)
T_TOL = 1.0  # [s]


@cache
def _run(name: str) -> mm.Run:
    backend, config, platform = CASES[name]
    return api.simulate(mm.load_scenario(bundled_config_path(f"{config}.yaml")), backend, platform=platform)


def _digest(run) -> str:
    return hashlib.sha256(np.ascontiguousarray(run.state).tobytes()).hexdigest()


def _picked(run) -> np.ndarray:
    """The compared rows: every STRIDE-th sample and the last one."""
    return np.unique(np.r_[np.arange(0, run.t.size, STRIDE), run.t.size - 1])


def _reference() -> tuple[dict, dict[str, np.ndarray]]:
    with np.load(REFERENCE_NPZ) as data:
        arrays = {key: data[key] for key in data.files}
    return json.loads(REFERENCE_JSON.read_text()), arrays


def _mismatch(name: str, run) -> str | None:
    """How ``run`` differs from the reference of case ``name`` beyond the tolerances (None: it does not)."""
    meta, arrays = _reference()
    ref = meta["runs"][name]
    if str(run.outcome) != ref["outcome"]:
        return f"outcome {run.outcome}, the reference {ref['outcome']}"
    if abs(run.t_final - ref["t_final"]) > T_TOL:
        return f"t_final {run.t_final:.4f} s, the reference {ref['t_final']:.4f} s"
    rows = _picked(run)
    ref_t, ref_state = arrays[f"{name}/t"], arrays[f"{name}/state"]
    common = min(rows.size, ref_t.size) - 1  # the last rows may sit on different samples
    if not np.allclose(run.t[rows[:common]], ref_t[:common], rtol=0, atol=1e-12):
        return "sampled at other times"
    deviation, tol = np.abs(run.state[rows[:common]] - ref_state[:common]).max(), STATE_TOL[CASES[name][0]]
    return f"the state moved by {deviation:.3g} (rounding moves it by < {tol:g})" if deviation > tol else None


@pytest.mark.parametrize("name", sorted(CASES))
def test_bundled_run_matches_its_reference(name):
    assert _mismatch(name, _run(name)) is None, name


def test_the_tolerance_passes_rounding_and_fails_a_real_change():
    """Another machine's rounding, as a 1-ulp change of x(0), passes (main's sha256 pins fail it); a
    change of δ by a factor 1 + 1e-6 fails."""
    scenario = mm.load_scenario(bundled_config_path("obstacle_free.yaml"))
    x0 = np.nextafter(scenario.initial_state, np.inf)
    x0[1:] = scenario.initial_state[1:]
    x0.setflags(write=False)
    rounded = api.simulate(dataclasses.replace(scenario, initial_state=x0), "ode")
    assert _digest(rounded) != _reference()[0]["runs"]["ode-obstacle_free"]["sha256"]  # not bit-identical
    assert _mismatch("ode-obstacle_free", rounded) is None
    delta = np.array(scenario.delta) * (1 + 1e-6)
    delta.setflags(write=False)
    changed = api.simulate(dataclasses.replace(scenario, delta=delta), "ode")
    assert "the state moved" in (_mismatch("ode-obstacle_free", changed) or "")


@pytest.mark.parametrize("name", sorted(CASES))
def test_bundled_run_is_bit_identical_on_the_machine_it_was_recorded_on(name):
    meta, _ = _reference()
    here, there = machine_fingerprint(), meta["fingerprint"]
    differs = {key: (there.get(key), value) for key, value in here.items() if there.get(key) != value}
    if differs:
        pytest.skip(f"bit pins were recorded on another machine (recorded, here): {differs}")
    assert _digest(_run(name)) == meta["runs"][name]["sha256"]


def record() -> None:
    """Write tests/data/bundled_runs.{npz,json} from this machine's runs."""
    DATA.mkdir(exist_ok=True)
    arrays, runs = {}, {}
    for name in CASES:
        run = _run(name)
        rows = _picked(run)
        arrays[f"{name}/t"], arrays[f"{name}/state"] = run.t[rows], run.state[rows]
        runs[name] = {
            "outcome": str(run.outcome),
            "t_final": run.t_final,
            "samples": int(run.t.size),
            "final_distance": run.final_distance,
            "sha256": _digest(run),
        }
        print(name, runs[name])
    np.savez_compressed(REFERENCE_NPZ, **arrays)
    REFERENCE_JSON.write_text(
        json.dumps({"fingerprint": machine_fingerprint(), "runs": runs}, indent=1) + "\n"
    )


if __name__ == "__main__":
    record()
