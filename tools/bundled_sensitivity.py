"""How far rounding and how far a tiny real change move each bundled run (the tolerances of
tests/test_bundled_runs.py).

For each run: the run as configured, then with every initial coordinate (and with x alone) moved
to the next float (1 ulp), and with δ·(1 + 1e-6) and δ·(1 + 1e-9); for each variant one JSON line
with the largest state difference over the samples both have (all coordinates, and x, y alone), the
shift of ``t_final`` and the outcome.

    PYTHONPATH=. python tools/bundled_sensitivity.py [CASE ...]   # CASE: an index into CASES
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time

import numpy as np

import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.config.load import bundled_config_path

CASES = [
    ("ode", "paper_3mm", None),
    ("ode", "obstacle_free", None),
    ("ode", "five_link", None),
    ("mujoco", "paper_3mm", "wheeled"),
    ("mujoco", "paper_3mm", "ideal"),
]


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _difference(a: mm.Run, b: mm.Run) -> dict:
    k = min(a.t.size, b.t.size) - 1  # the grid samples both have (the last one is off the grid)
    d = np.abs(a.state[:k] - b.state[:k])
    return {"max": float(d.max()), "max_xy": float(d[:, :2].max()), "t_final": abs(a.t_final - b.t_final),
            "outcome": str(b.outcome), "samples": [int(a.t.size), int(b.t.size)]}  # fmt: skip


def _variants(sc: mm.Scenario) -> dict[str, mm.Scenario]:
    x_up = sc.initial_state.copy()
    x_up[0] = np.nextafter(x_up[0], np.inf)
    return {
        "ulp_all": dataclasses.replace(sc, initial_state=_read_only(np.nextafter(sc.initial_state, np.inf))),
        "ulp_x": dataclasses.replace(sc, initial_state=_read_only(x_up)),
        "delta_1e-6": dataclasses.replace(sc, delta=_read_only(np.array(sc.delta) * (1 + 1e-6))),
        "delta_1e-9": dataclasses.replace(sc, delta=_read_only(np.array(sc.delta) * (1 + 1e-9))),
    }


def main(which: list[int]) -> None:
    for i in which:
        backend, config, platform = CASES[i]
        sc = mm.load_scenario(bundled_config_path(f"{config}.yaml"))
        start = time.perf_counter()
        base = api.simulate(sc, backend, platform=platform)
        line = {
            "case": f"{backend}-{config}-{platform}",
            "outcome": str(base.outcome),
            "t_final": base.t_final,
        }
        for name, variant in _variants(sc).items():
            line[name] = _difference(base, api.simulate(variant, backend, platform=platform))
        line["wall_s"] = round(time.perf_counter() - start)
        print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or list(range(len(CASES))))
