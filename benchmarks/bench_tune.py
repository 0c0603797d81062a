"""Cost of one guided ODE run against its compiled kernels (tuning runs thousands of them).

Target: a warm guided ODE run of ``configs/paper_guided.yaml`` takes ≤ 2× the time spent in its
compiled kernels (the closed loop's ẋ, its Jacobian, the avoidance minima checked per step).

Both are CPU time of this thread (time descheduled on a shared machine does not count): the run's
best of ``--repeats``, and the kernels' sum over one more run with each kernel call timed. With
``--against REV`` the same run is timed on the package as of git revision REV (``git archive``
into a temporary folder, run in a subprocess) and printed side by side; its trajectory hash must
equal this tree's, else the comparison says so. The kernel time is this tree's for both: the
kernels and their call counts are the same when the trajectories are.

    python benchmarks/bench_tune.py [--against main] [--config configs/paper_guided.yaml]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _digest(run) -> str:
    h = hashlib.sha256()
    for array in (run.t, run.state, run.u, run.L, run.minima):
        h.update(np.ascontiguousarray(array).tobytes())
    h.update(str(run.outcome).encode())
    return h.hexdigest()[:16]


def _ode():
    """The ODE backend module of this tree or of an older one (before the package's re-layout)."""
    try:
        from mm_mujoco.ode import backend
    except ImportError:
        from mm_mujoco import ode as backend
    return backend


def _run_time(config: str, repeats: int) -> tuple[float, object]:
    """The best thread CPU time of ``repeats`` warm runs, and the last run."""
    from mm_mujoco.config import load_scenario

    ode = _ode()

    scenario = load_scenario(config)
    ode.simulate(scenario)  # compiles (or loads the cache) and plans nothing: the route is planned at load
    best, run = np.inf, None
    for _ in range(repeats):
        start = time.thread_time()
        run = ode.simulate(scenario)
        best = min(best, time.thread_time() - start)
    return best, run


def _kernel_time(config: str) -> tuple[float, dict[str, int]]:
    """Thread CPU time inside the model's ẋ, Jacobian and family-minima calls over one run."""
    from mm_mujoco.config import load_scenario

    ode = _ode()
    from mm_mujoco.robot_models import model_of

    scenario = load_scenario(config)
    cls = type(model_of(scenario))
    spent = {"rhs": 0.0, "jacobian": 0.0, "minima": 0.0}
    calls = dict.fromkeys(spent, 0)

    def timed(name, fn):
        def wrapper(*args):
            start = time.thread_time()
            out = fn(*args)
            spent[name] += time.thread_time() - start
            calls[name] += 1
            return out

        return wrapper

    saved = {
        k: cls.__dict__[k] for k in ("rhs_kernel", "jacobian_kernel", "family_minima") if k in cls.__dict__
    }
    try:
        cls.rhs_kernel = staticmethod(timed("rhs", cls.rhs_kernel))
        cls.jacobian_kernel = staticmethod(timed("jacobian", cls.jacobian_kernel))
        cls.family_minima = timed("minima", cls.family_minima)
        ode.simulate(scenario)
    finally:
        for key in ("rhs_kernel", "jacobian_kernel", "family_minima"):
            if key in saved:
                setattr(cls, key, saved[key])
    return sum(spent.values()), calls


def _against(rev: str, config: str, repeats: int) -> dict:
    """The run time of the package at ``rev``, measured in a subprocess."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True)
        subprocess.run(["tar", "-x", "-C", tmp], input=archive.stdout, check=True)
        env = {**os.environ, "PYTHONPATH": tmp}
        out = subprocess.run(
            [sys.executable, __file__, "--json", "--config", str(ROOT / config), "--repeats", str(repeats)],
            env=env, cwd=tmp, check=True, capture_output=True, text=True,
        )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--config", default="configs/paper_guided.yaml")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--against", help="a git revision to time side by side (e.g. main)")
    parser.add_argument("--json", action="store_true", help="print only this tree's run time (as JSON)")
    args = parser.parse_args()
    run_s, run = _run_time(args.config, args.repeats)
    if args.json:
        print(json.dumps({"run_s": run_s, "digest": _digest(run), "outcome": str(run.outcome)}))
        return
    kernel_s, calls = _kernel_time(args.config)
    print(f"{args.config}: outcome {run.outcome} at t = {run.t_final:.2f} s, trajectory {_digest(run)}")
    print(f"kernel calls: {calls}; kernel CPU time {kernel_s:.3f} s")
    print(f"this tree: run {run_s:.3f} s, ratio run / kernels {run_s / kernel_s:.2f} (target ≤ 2)")
    if args.against:
        old = _against(args.against, args.config, args.repeats)
        same = "identical" if old["digest"] == _digest(run) else f"DIFFERENT ({old['digest']})"
        print(f"{args.against}: run {old['run_s']:.3f} s, ratio run / kernels {old['run_s'] / kernel_s:.2f}; "
              f"outcome {old['outcome']}, trajectory {same}")  # fmt: skip


if __name__ == "__main__":
    main()
