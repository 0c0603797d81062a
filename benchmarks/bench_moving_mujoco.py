"""MuJoCo: per-simulated-second cost of a run with moving obstacles against its static twin.

    python benchmarks/bench_moving_mujoco.py [--seeds 0 1 2] [--t-max 40] [--repeats 3]

Target (moving obstacles): a moving-obstacle run costs no more than 1.5× the static run per
simulated second. The same Table II guided layouts (bundled paper_guided.yaml; wheeled with
guidance.pull 1 as configs/batch/guided_mujoco.yaml) with and without
``obstacles.random.moving: {fraction: 0.25, speed: [0.1, 0.3]}``, per platform, in one process
after a warm-up (numba compiled). Each cost is the thread CPU time of :func:`simulate` (model
compiled and the run assembled included) over the simulated time it reached, the best of
``--repeats`` with moving and static alternating (CPU time, best-of: the machine may be shared).
"""

from __future__ import annotations

import argparse
import statistics
import time

from mm_mujoco.config.load import bundled_config_path, load_yaml, resolve
from mm_mujoco.sim.backend import simulate

MOVING = {"fraction": 0.25, "speed": [0.1, 0.3]}
PULL = {"ideal": 4.0, "wheeled": 1.0}  # the bundled guided settings per platform


def scenario(seed: int, t_max: float, moving: bool, platform: str):
    raw = load_yaml(bundled_config_path("paper_guided.yaml"))
    raw["obstacles"]["random"]["seed"] = seed
    if moving:
        raw["obstacles"]["random"]["moving"] = MOVING
    raw["sim"]["t_max"] = t_max
    raw["guidance"]["pull"] = PULL[platform]
    raw.setdefault("mujoco", {})["platform"] = platform
    return resolve(raw)


def cost(sc) -> tuple[float, float]:
    """(CPU seconds per simulated second, simulated seconds) of one run."""
    start = time.thread_time()
    run = simulate(sc)
    t = max(float(run.t[-1]), 1e-9)
    return (time.thread_time() - start) / t, t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--t-max", type=float, default=40.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--platforms", nargs="+", default=["ideal", "wheeled"])
    args = parser.parse_args()
    for platform in args.platforms:
        for moving in (True, False):  # compile both specialisations
            simulate(scenario(0, 0.5, moving, platform))
        ratios = []
        for seed in args.seeds:
            pair = {m: scenario(seed, args.t_max, m, platform) for m in (False, True)}
            best = {False: float("inf"), True: float("inf")}
            reached = {}
            for _ in range(args.repeats):
                for m in (False, True):
                    c, reached[m] = cost(pair[m])
                    best[m] = min(best[m], c)
            ratio = best[True] / best[False]
            ratios.append(ratio)
            print(
                f"{platform} seed {seed}: static {best[False] * 1e3:.1f} ms/sim-s ({reached[False]:.1f} s), "
                f"moving {best[True] * 1e3:.1f} ms/sim-s ({reached[True]:.1f} s), ratio {ratio:.2f}"
            )
        print(
            f"{platform}: median ratio moving/static over {len(ratios)} seeds "
            f"{statistics.median(ratios):.2f}, max {max(ratios):.2f} (target <= 1.5)"
        )


if __name__ == "__main__":
    main()
