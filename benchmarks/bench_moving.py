"""Per-simulated-second cost of a run with moving obstacles against the same run with them fixed.

    .venv/bin/python benchmarks/bench_moving.py [--seeds 0 1 2] [--t-max 100] [--backend ode] [--repeats 3]

Target (moving obstacles): a moving-obstacle run costs no more than 1.5× the static run per simulated
second. The same Table II layouts (bundled paper_guided.yaml) with and without
``obstacles.random.moving: {fraction: 0.25, speed: [0.1, 0.3]}``, alternated in one process after a
warm-up (numba compiled), the CPU time of each (``time.process_time``: time descheduled on a shared
machine does not count) divided by the simulated time it reached, the least of ``--repeats``. Also
printed: the solver's right-hand-side evaluations per simulated second (ODE), which separate the
moving run's extra steps (its step cap, steps retried inside) from its extra cost per step (the
CPU time per evaluation, moving over static: the ratio divided by the evaluations' ratio).

Measured (docs/moving_obstacles.md, "Cost per simulated second"): ``--against 7cab6b1 --seeds 0 1 2
3 4 5 --t-max 100 --repeats 2`` twice at load ~4: median 1.72 and 1.76 (7cab6b1: 1.83, 1.86);
seed 3 2.46–2.55, its evaluations 2.14×.

With ``--against REV`` the package as of git revision REV (extracted as ``bench_tune.py`` does, run
in a subprocess) is timed too, run by run alternately with this tree (static and moving of one
seed, then the other tree's), and the sha256 of each run's ``t`` and ``state`` must equal this
tree's, else the row says so.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

from mm_mujoco import api
from mm_mujoco.config.load import bundled_config_path, load_yaml, resolve

MOVING = {"fraction": 0.25, "speed": [0.1, 0.3]}


def scenario(seed: int, t_max: float, moving: bool, backend: str):
    raw = load_yaml(bundled_config_path("paper_guided.yaml"))
    raw["obstacles"]["random"]["seed"] = seed
    if moving:
        raw["obstacles"]["random"]["moving"] = MOVING
    raw["sim"]["t_max"] = t_max
    if backend == "mujoco":
        raw.setdefault("mujoco", {})["platform"] = "ideal"
    return resolve(raw)


def cost(seed: int, t_max: float, moving: bool, backend: str) -> tuple[float, float, str, str]:
    """CPU seconds and solver evaluations (ODE; else 0) per simulated second of one run, how it
    ended, and the sha256 of its t and state."""
    sc = scenario(seed, t_max, moving, backend)
    start = time.process_time()
    run = api.simulate(sc, backend=backend)
    spent = time.process_time() - start
    simulated = max(float(run.t[-1]), 1e-9)
    evaluations = float(run.extra_summary.get("solver_steps", 0)) / simulated
    digest = hashlib.sha256()
    for array in (run.t, run.state):
        digest.update(np.ascontiguousarray(array).tobytes())
    return spent / simulated, evaluations, f"{run.outcome} at {run.t[-1]:.1f} s", digest.hexdigest()[:16]


def _serve() -> None:
    """Answer "SEED T_MAX MOVING BACKEND" lines on stdin with one JSON line each (the other tree)."""
    for line in sys.stdin:
        seed, t_max, moving, backend = line.split()
        print(json.dumps(cost(int(seed), float(t_max), moving == "1", backend)), flush=True)


class _Other:
    """The package as of a git revision, timed in a subprocess (:func:`_serve`)."""

    def __init__(self, rev: str) -> None:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from bench_tune import _extracted

        folder = _extracted(rev)
        self.process = subprocess.Popen(
            [sys.executable, os.path.abspath(__file__), "--serve"],
            env={**os.environ, "PYTHONPATH": folder},
            cwd=folder,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def cost(self, seed: int, t_max: float, moving: bool, backend: str) -> tuple[float, float, str, str]:
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(f"{seed} {t_max} {int(moving)} {backend}\n")
        self.process.stdin.flush()
        return tuple(json.loads(self.process.stdout.readline()))  # type: ignore[return-value]


def _pair(measure, seed: int, args, repeats: list) -> None:
    repeats.append(
        (measure(seed, args.t_max, False, args.backend), measure(seed, args.t_max, True, args.backend))
    )


def _row(pairs: list) -> tuple[float, str]:
    """The ratio moving/static of the least of each, and the row's text."""
    static, static_ev, static_end, _ = min(p[0] for p in pairs)
    moving, moving_ev, moving_end, _ = min(p[1] for p in pairs)
    text = (
        f"static {static * 1e3:.1f} ms/sim-s ({static_end}), moving {moving * 1e3:.1f} "
        f"ms/sim-s ({moving_end}), ratio {moving / static:.2f}; evaluations/sim-s {static_ev:.0f} "
        f"vs {moving_ev:.0f} (ratio {moving_ev / max(static_ev, 1e-9):.2f}); CPU per evaluation, "
        f"moving/static {(moving / max(moving_ev, 1e-9)) / (static / max(static_ev, 1e-9)):.2f}"
    )
    return moving / static, text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--t-max", type=float, default=60.0)
    parser.add_argument("--backend", default="ode", choices=["ode", "mujoco"])
    parser.add_argument(
        "--repeats", type=int, default=1, help="each the least CPU time of this many, alternated"
    )
    parser.add_argument("--against", help="a git revision to time side by side (e.g. main)")
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        _serve()
        return
    other = _Other(args.against) if args.against else None
    for measure in (cost, *([other.cost] if other else [])):
        measure(0, 1.0, True, args.backend)  # compile
        measure(0, 1.0, False, args.backend)
    print(f"load average (1/5/15 min) {'/'.join(f'{v:.2f}' for v in os.getloadavg())}")
    ratios: dict[str, list[float]] = {"this": [], "other": []}
    for seed in args.seeds:
        mine: list = []
        theirs: list = []
        for _ in range(args.repeats):
            _pair(cost, seed, args, mine)
            if other is not None:
                _pair(other.cost, seed, args, theirs)
        ratio, text = _row(mine)
        ratios["this"].append(ratio)
        print(f"seed {seed}: {text}")
        if other is not None:
            ratio, text = _row(theirs)
            ratios["other"].append(ratio)
            same = all(m[k][3] == t[k][3] for m, t in zip(mine, theirs, strict=True) for k in (0, 1))
            cheaper = [min(m[k][0] for m in mine) / min(t[k][0] for t in theirs) for k in (0, 1)]
            print(
                f"  {args.against}: {text}; this/{args.against} static {cheaper[0]:.2f} moving "
                f"{cheaper[1]:.2f}; trajectories {'identical' if same else 'DIFFERENT'}"
            )
    print(
        f"median ratio moving/static over {len(args.seeds)} seeds ({args.backend}): "
        f"{statistics.median(ratios['this']):.2f} (target <= 1.5)"
        + (f"; {args.against}: {statistics.median(ratios['other']):.2f}" if other else "")
    )
    print(f"load average (1/5/15 min) {'/'.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
