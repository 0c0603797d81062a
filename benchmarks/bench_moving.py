"""Per-simulated-second cost of a run with moving obstacles against the same run with them fixed.

    .venv/bin/python benchmarks/bench_moving.py [--seeds 0 1 2] [--t-max 100] [--backend ode] [--repeats 3]

Target (moving obstacles): a moving-obstacle run costs no more than 1.5× the static run per simulated
second. The same Table II layouts (bundled paper_guided.yaml) with and without
``obstacles.random.moving: {fraction: 0.25, speed: [0.1, 0.3]}``, alternated in one process after a
warm-up (numba compiled), the CPU time of each (``time.process_time``: time descheduled on a shared
machine does not count) divided by the simulated time it reached, the least of ``--repeats``. Also
printed: the solver's right-hand-side evaluations per simulated second (ODE), which separate the
moving run's extra steps (its step cap, steps retried inside) from its extra cost per step.
"""

from __future__ import annotations

import argparse
import statistics
import time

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


def cost(seed: int, t_max: float, moving: bool, backend: str) -> tuple[float, float, str]:
    """CPU seconds and solver evaluations (ODE; else 0) per simulated second of one run, and
    how it ended."""
    sc = scenario(seed, t_max, moving, backend)
    start = time.process_time()
    run = api.simulate(sc, backend=backend)
    simulated = max(float(run.t[-1]), 1e-9)
    evaluations = float(run.extra_summary.get("solver_steps", 0)) / simulated
    return (time.process_time() - start) / simulated, evaluations, f"{run.outcome} at {run.t[-1]:.1f} s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--t-max", type=float, default=60.0)
    parser.add_argument("--backend", default="ode", choices=["ode", "mujoco"])
    parser.add_argument(
        "--repeats", type=int, default=1, help="each the least CPU time of this many, alternated"
    )
    args = parser.parse_args()
    cost(0, 1.0, True, args.backend)  # compile
    cost(0, 1.0, False, args.backend)
    ratios = []
    for seed in args.seeds:
        pairs = [
            (cost(seed, args.t_max, False, args.backend), cost(seed, args.t_max, True, args.backend))
            for _ in range(args.repeats)
        ]
        static, static_ev, static_end = min(p[0] for p in pairs)
        moving, moving_ev, moving_end = min(p[1] for p in pairs)
        ratios.append(moving / static)
        print(
            f"seed {seed}: static {static * 1e3:.1f} ms/sim-s ({static_end}), moving {moving * 1e3:.1f} "
            f"ms/sim-s ({moving_end}), ratio {moving / static:.2f}; evaluations/sim-s {static_ev:.0f} "
            f"vs {moving_ev:.0f} (ratio {moving_ev / max(static_ev, 1e-9):.2f})"
        )
    print(
        f"median ratio moving/static over {len(ratios)} seeds ({args.backend}): {statistics.median(ratios):.2f} "  # noqa: E501
        f"(target <= 1.5)"
    )


if __name__ == "__main__":
    main()
