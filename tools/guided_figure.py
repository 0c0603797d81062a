"""The README's side-by-side picture: one Table II layout, faithful (stalls) and guided (arrives).

python tools/guided_figure.py [--seed 0] [--out docs/guided_vs_faithful.png]
"""

from __future__ import annotations

import argparse

import matplotlib

import mm_mujoco as mm
from mm_mujoco.ode import backend as ode
from mm_mujoco.report import plots


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="docs/guided_vs_faithful.png")
    args = parser.parse_args()
    config = mm.config.load.bundled_config_path("paper_guided.yaml")
    runs = [
        ode.simulate(mm.load_scenario(config, seed=args.seed, overrides=[("guidance.mode", mode)]))
        for mode in ("none", "route")
    ]
    titles = [
        f"faithful LbCS (guidance: none), seed {args.seed}",
        f"guided LbCS (guidance: route), seed {args.seed}",
    ]
    with matplotlib.rc_context(plots.STYLE):
        plots.save_figure(plots.side_by_side_figure(runs, titles), args.out)
    for run in runs:
        print(run.scenario.guidance.mode, run.outcome, f"{run.t_final:.1f} s", run.message)


if __name__ == "__main__":
    main()
