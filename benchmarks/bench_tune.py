"""Cost of one guided ODE run against its compiled kernels (tuning runs thousands of them).

Target: a warm guided ODE run of ``configs/paper_guided.yaml`` takes ≤ 2× the time spent in its
compiled kernels.

Kernel time: the thread CPU time of one run spent inside the model's compiled kernels the run
cannot do without: the closed loop's ẋ (``rhs_kernel``), its Jacobian (``jacobian_kernel``) and
the avoidance minima of the barrier-domain check (``family_minima``), each call timed, numba's
dispatch included, less the timer's own cost per call (measured on a no-op in the same process).
Run time: the thread CPU time of a whole warm run (time descheduled on a shared machine does not
count), the best of ``--repeats``. Both trees are measured the same way, each in its own process:
with ``--against REV`` the package as of git revision REV (``git archive`` into a temporary
folder, run in a subprocess) is timed seed by seed alternately with this tree, and its trajectory
hash must equal this tree's, else the row says so.

Measured (docs/tune.md, "Cheap runs", for the table): ``--against main --seed 200 201 202 203 204``
on the 2-core machine shared with ~8 sessions (load average 12): run / kernels 1.79–2.97 for this
tree against 2.35–3.67 for main, the run 0.75–0.92 of main's CPU time, trajectories identical. The
target is met on seed 200 only there; at that load the ratios scatter by ±0.3 between calls. Later,
``--against 7cab6b1`` twice at load ~4: 2.09–2.76 against 2.34–3.59, the run 0.78–1.15 of 7cab6b1's.

    python benchmarks/bench_tune.py [--against main] [--seed 200 201 ...] [--config configs/paper_guided.yaml]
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
KERNELS = ("rhs_kernel", "jacobian_kernel", "family_minima")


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


def _timed(spent: dict, calls: dict, name: str, fn):
    def wrapper(*args):
        start = time.thread_time()
        out = fn(*args)
        spent[name] += time.thread_time() - start
        calls[name] += 1
        return out

    return wrapper


def _timer_cost() -> float:
    """Seconds the timing wrapper itself adds to one call (measured on a no-op, best of 5)."""
    spent, calls = {"noop": 0.0}, {"noop": 0}
    noop = _timed(spent, calls, "noop", lambda *args: None)
    best = np.inf
    for _ in range(5):
        spent["noop"] = 0.0
        for _ in range(20000):
            noop(1.0, 2.0)
        best = min(best, spent["noop"] / 20000)
    return best


def _kernel_time(scenario) -> tuple[float, dict[str, int]]:
    """Thread CPU time inside the model's ẋ, Jacobian and family-minima calls over one run."""
    from mm_mujoco.robot_models import model_of

    ode = _ode()
    cls = type(model_of(scenario))
    spent = {"rhs": 0.0, "jacobian": 0.0, "minima": 0.0}
    calls = dict.fromkeys(spent, 0)
    saved = {k: cls.__dict__[k] for k in KERNELS if k in cls.__dict__}
    try:
        cls.rhs_kernel = staticmethod(_timed(spent, calls, "rhs", cls.rhs_kernel))
        cls.jacobian_kernel = staticmethod(_timed(spent, calls, "jacobian", cls.jacobian_kernel))
        cls.family_minima = _timed(spent, calls, "minima", cls.family_minima)
        ode.simulate(scenario)
    finally:
        for key in KERNELS:
            if key in saved:
                setattr(cls, key, saved[key])
    return sum(spent.values()) - _timer_cost() * sum(calls.values()), calls


class _Tree:
    """The measurements of the package this process imports (scenarios loaded once per seed)."""

    def __init__(self, config: str) -> None:
        self.config, self.scenarios = config, {}

    def scenario(self, seed: int | None):
        if seed not in self.scenarios:
            from mm_mujoco.config import load_scenario

            self.scenarios[seed] = load_scenario(self.config, seed=seed)
            _ode().simulate(
                self.scenarios[seed]
            )  # compiles (or loads the cache); the route is planned at load
        return self.scenarios[seed]

    def run(self, seed: int | None) -> dict:
        """The thread CPU time of one warm run."""
        scenario = self.scenario(seed)
        start = time.thread_time()
        run = _ode().simulate(scenario)
        spent = time.thread_time() - start
        return {
            "run_s": spent,
            "digest": _digest(run),
            "outcome": str(run.outcome),
            "t_final": float(run.t_final),
        }

    def kernels(self, seed: int | None) -> dict:
        kernel_s, calls = _kernel_time(self.scenario(seed))
        return {"kernel_s": kernel_s, "calls": calls}


def _serve(config: str) -> None:
    """Answer "SEED run|kernels" lines on stdin with one JSON line each (the side-by-side's other tree)."""
    tree = _Tree(config)
    for line in sys.stdin:
        seed, kind = line.split()
        print(json.dumps(getattr(tree, kind)(None if seed == "-" else int(seed))), flush=True)


class _Other:
    """The package extracted in ``folder``, measured in a subprocess (:func:`_serve`)."""

    def __init__(self, folder: str, config: str) -> None:
        self.process = subprocess.Popen(
            [sys.executable, __file__, "--serve", "--config", str(ROOT / config)],
            env={**os.environ, "PYTHONPATH": folder},
            cwd=folder,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def ask(self, seed: int | None, kind: str) -> dict:
        assert self.process.stdin is not None and self.process.stdout is not None
        self.process.stdin.write(f"{'-' if seed is None else seed} {kind}\n")
        self.process.stdin.flush()
        return json.loads(self.process.stdout.readline())

    def close(self) -> None:
        assert self.process.stdin is not None
        self.process.stdin.close()
        self.process.wait()


def _best(results: list[dict], key: str) -> dict:
    return min(results, key=lambda r: r[key])


def _measure(tree, seed: int | None, repeats: int, other: _Other | None) -> tuple[dict, dict | None]:
    """This tree's and the other's best run and best kernel time, measured alternately."""
    mine: dict[str, list[dict]] = {"run": [], "kernels": []}
    theirs: dict[str, list[dict]] = {"run": [], "kernels": []}
    for _ in range(repeats):
        for kind in ("run", "kernels"):
            mine[kind].append(getattr(tree, kind)(seed))
            if other is not None:
                theirs[kind].append(other.ask(seed, kind))
    new = {**_best(mine["run"], "run_s"), **_best(mine["kernels"], "kernel_s")}
    old = {**_best(theirs["run"], "run_s"), **_best(theirs["kernels"], "kernel_s")} if other else None
    return new, old


def _extracted(rev: str) -> str:
    """The package as of ``rev``, extracted once into a folder named by its commit and kept (its
    numba cache with it: a fresh folder compiles every kernel again, a minute of start-up)."""
    sha = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", rev], check=True, capture_output=True, text=True
    ).stdout.strip()
    folder = Path(tempfile.gettempdir()) / f"bench_tune-{sha[:12]}"
    if not (folder / "mm_mujoco").is_dir():
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", sha], check=True, capture_output=True)
        partial = Path(tempfile.mkdtemp(prefix=folder.name + ".", dir=folder.parent))
        subprocess.run(["tar", "-x", "-C", str(partial)], input=archive.stdout, check=True)
        partial.rename(folder)  # whole or not at all: an interrupted extraction is not reused
    return str(folder)


def _cells(m: dict) -> str:
    return f"{m['run_s']:9.3f} {m['kernel_s']:9.3f} {m['run_s'] / m['kernel_s']:5.2f}"


def _load() -> str:
    return "/".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--config", default="configs/paper_guided.yaml")
    parser.add_argument(
        "--seed", type=int, nargs="*", default=[None], help="layout seeds (default: the config's)"
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--against", help="a git revision to time side by side (e.g. main)")
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve:
        _serve(args.config)
        return
    tree = _Tree(args.config)
    other = _Other(_extracted(args.against), args.config) if args.against else None
    print(f"{args.config}: thread CPU seconds, each the best of {args.repeats}, the trees alternately")
    print(f"load average (1/5/15 min) {_load()}")
    head = "seed  outcome     t_final   this: run   kernels ratio"
    print(head + (f"   {args.against}: run   kernels ratio  trajectory" if args.against else ""))
    for seed in args.seed:
        new, old = _measure(tree, seed, args.repeats, other)
        name = seed if seed is not None else "-"
        row = f"{name:>4}  {new['outcome']:<10} {new['t_final']:8.2f}   {_cells(new)}"
        if old is not None:
            same = "identical" if old["digest"] == new["digest"] else f"DIFFERENT ({old['digest']})"
            row += f"   {_cells(old)}  {same}"
        print(row, flush=True)
    if other is not None:
        other.close()
    print(f"kernel calls (last seed, this tree): {new['calls']}; load average {_load()}; target ratio ≤ 2")


if __name__ == "__main__":
    main()
