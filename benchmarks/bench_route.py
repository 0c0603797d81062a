"""Route planning speed (issue 10): a 50 m × 50 m Table II workspace on a 0.25 m grid.

Target: well under a second per plan. Prints the median and the worst planning wall time over
seeds 0–19 (each planned 3 times, best kept, so the number is the planner's and not the
machine's noise), the route length and the waypoint count.
"""

from __future__ import annotations

import time

import numpy as np

import mm_mujoco as mm
from mm_mujoco.guidance.planner import plan_route
from mm_mujoco.scenario import GuidanceSettings


def main() -> None:
    settings = GuidanceSettings(mode="route", grid=0.25)
    times, lengths, counts = [], [], []
    for seed in range(20):
        scenario = mm.load_scenario(seed=seed)
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            route = plan_route(scenario, settings)
            best = min(best, time.perf_counter() - start)
        times.append(best)
        lengths.append(route.length)
        counts.append(len(route.waypoints))
    cells = int(scenario.workspace[0] / settings.grid) * int(scenario.workspace[1] / settings.grid)
    print(
        f"planning, {cells} cells ({settings.grid} m), seeds 0-19: median {np.median(times):.3f} s, "
        f"worst {max(times):.3f} s (target: well under 1 s)"
    )
    print(
        f"route length median {np.median(lengths):.1f} m, waypoints median {np.median(counts):.0f} "
        f"(spacing {settings.spacing} m)"
    )


if __name__ == "__main__":
    main()
