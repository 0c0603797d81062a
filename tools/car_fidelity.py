"""MuJoCo against the ODE over the seeds of two batch folders (the car model's fidelity target).

    python tools/car_fidelity.py --ode runs/car_guided_seeds --mujoco runs/car_mujoco \
        [--outcome 18=timeout ...] [--exceptions runs/car_mujoco_exceptions]

Pairs the runs of the two folders by ``obstacles.random.seed`` (each run's ``batch_row.json``),
counts the seeds with the same outcome, and where both arrive measures the end-effector paths'
Fréchet distance as the comparison does (:func:`mm_mujoco.fidelity.metrics.path_distances`: both paths
resampled by arc length). ``--outcome SEED=OUTCOME`` replaces an ODE row's outcome (a run that
the batch's wall limit stopped, ``timeout_wall``, and was measured again without it). Prints a
markdown report; ``--exceptions DIR`` writes the full comparison (``fidelity.md``) of every seed
whose outcome differs into DIR/seed-NN, from the saved runs (nothing is simulated again).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mm_mujoco.fidelity import metrics
from mm_mujoco.fidelity.compare import write_comparison
from mm_mujoco.runs.results import load_run


def rows_by_seed(folder: Path) -> dict[int, tuple[dict, Path]]:
    """seed → (batch row, run directory) of a batch folder: its ``results.jsonl`` (every row, also
    those of runs that left no directory) and each run's ``batch_row.json``."""
    rows = [json.loads(line) for line in (folder / "results.jsonl").read_text().splitlines() if line.strip()]
    rows += [json.loads(f.read_text()) for f in sorted((folder / "runs").glob("run-*/batch_row.json"))]
    return {int(row["obstacles.random.seed"]): (row, folder / "runs" / row["run_id"]) for row in rows}


def ee_path(run_dir: Path) -> np.ndarray:
    with np.load(run_dir / "trajectory.npz") as data:
        return data["state"][:, :2].copy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ode", type=Path, required=True)
    parser.add_argument("--mujoco", type=Path, required=True)
    parser.add_argument("--outcome", action="append", default=[], metavar="SEED=OUTCOME")
    parser.add_argument("--exceptions", type=Path, default=None)
    args = parser.parse_args()
    ode, mj = rows_by_seed(args.ode), rows_by_seed(args.mujoco)
    known = {int(s): o for s, o in (item.split("=") for item in args.outcome)}
    seeds = sorted(set(ode) & set(mj))
    same, differ, frechet = [], [], {}
    for seed in seeds:
        (orow, odir), (mrow, mdir) = ode[seed], mj[seed]
        o_out = known.get(seed, orow["outcome"])
        (same if o_out == mrow["outcome"] else differ).append(seed)
        if o_out == mrow["outcome"] == "reached":
            frechet[seed] = metrics.path_distances(ee_path(odir), ee_path(mdir)).frechet
    values = np.array(list(frechet.values()))
    print(f"seeds paired: {len(seeds)}; same outcome: {len(same)} ({100 * len(same) / len(seeds):.0f} %)")
    if values.size:
        worst = sorted(frechet, key=frechet.get, reverse=True)[:8]
        print(
            f"both reached: {values.size}; end-effector path Fréchet [m]: median {np.median(values):.3f}, "
            f"90th pct {np.percentile(values, 90):.3f}, max {values.max():.3f} (seed {worst[0]}), "
            f"≤ 0.2 m: {np.count_nonzero(values <= 0.2)} of {values.size}"
        )
        print("largest: " + ", ".join(f"{s}: {frechet[s]:.3f}" for s in worst))
    print("\n| seed | ODE | t [s] | d [m] | MuJoCo | t [s] | d [m] |\n|---|---|---|---|---|---|---|")
    for seed in differ:
        (orow, _), (mrow, _) = ode[seed], mj[seed]
        o_out = known.get(seed, orow["outcome"]) + (" (rerun)" if seed in known else "")
        cells = [
            o_out,
            f"{orow['t_final']:.1f}",
            f"{orow['final_distance']:.2f}",
            mrow["outcome"],
            f"{mrow['t_final']:.1f}",
            f"{mrow['final_distance']:.2f}",
        ]
        print(f"| {seed} | " + " | ".join(cells) + " |")
    if args.exceptions is not None:
        for seed in differ:
            odir, mdir = ode[seed][1], mj[seed][1]
            if (odir / "trajectory.npz").exists() and (mdir / "trajectory.npz").exists():
                out = args.exceptions / f"seed-{seed:02d}"
                write_comparison(load_run(odir), {"wheeled": load_run(mdir)}, out)
                print(f"seed {seed}: {out / 'fidelity.md'}")


if __name__ == "__main__":
    main()
