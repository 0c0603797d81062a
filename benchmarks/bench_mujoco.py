"""MuJoCo backend speed targets (issue 3), measured side by side in one run; prints ratios.

1. Closed-loop step rate against the physics-only step rate of the same model (mj_step with the
   keyframe's fixed controls, from a Python loop as a user would write it; also from the same
   compiled loop the backend uses), per platform. Target: closed loop ≥ 50 % of physics-only.
2. The bundled paper scenario in the ``wheeled`` variant, start to outcome, on one core.
   Target: ≥ 50× real time (simulated seconds per second of loop wall time).
3. The closed loop with the car model against the paper model's, per platform (issue 11): the
   same layout and pose, the first N physics steps, thread CPU time, the two alternating over
   the repeats and each keeping its best. No target: the two robots move differently, so the
   physics costs differ (MuJoCo's solver iterations per step are printed); the target on the
   car controller's own cost is bench_core's.

Usage: python benchmarks/bench_mujoco.py [--steps N]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from bench_core import car_twin
from numba import njit

import mm_mujoco as mm
from mm_mujoco.sim import backend as mb
from mm_mujoco.sim import mjlib


@njit(cache=True)
def _physics_only(m_addr, d_addr, steps):
    for _ in range(steps):
        mjlib.mj_step1(m_addr, d_addr)
        mjlib.mj_step2(m_addr, d_addr)


def _best_rate(run, steps: int, repeats: int) -> float:
    """Best of ``repeats`` timings of ``run(steps)`` [steps/s] (the least disturbed one)."""
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        run(steps)
        best = min(best, time.perf_counter() - start)
    return steps / best


def _fresh(sc, platform):
    model, data = mb.load_physics(sc, platform)
    return model, data


def step_rates(sc, platform: str, steps: int, repeats: int) -> dict[str, float]:
    model, data = _fresh(sc, platform)

    def python_loop(count):
        mujoco.mj_resetDataKeyframe(model, data, model.key("initial").id)
        for _ in range(count):
            mujoco.mj_step(model, data)

    def compiled_loop(count):
        mujoco.mj_resetDataKeyframe(model, data, model.key("initial").id)
        _physics_only(model._address, data._address, count)

    def closed_loop(count):
        loop = mb.ClosedLoop(sc, platform)
        start = time.perf_counter()
        while loop.k < count:
            loop.advance(count)
        return time.perf_counter() - start

    compiled_loop(10)
    mb.ClosedLoop(sc, platform).advance(10)  # compile / load the kernels
    rates = {
        "physics_python": _best_rate(python_loop, steps, repeats),
        "physics_compiled": _best_rate(compiled_loop, steps, repeats),
    }
    best = min(closed_loop(steps) for _ in range(repeats))  # setup excluded
    rates["closed_loop"] = steps / best
    return rates


def _solver_iterations(sc, platform: str, steps: int) -> float:
    """Mean MuJoCo constraint-solver iterations per physics step over the first ``steps``."""
    loop = mb.ClosedLoop(sc, platform)
    total = 0
    for k in range(steps):
        loop.advance(k)
        total += int(loop.data.solver_niter[0])
    return total / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    sc = mm.load_scenario()
    print(
        f"paper scenario: n = {sc.n}, {len(sc.ellipse_center)} ellipses, "
        f"{len(sc.rod_start)} rods, timestep {sc.mujoco.timestep} s"
    )
    for platform in ("wheeled", "ideal"):
        r = step_rates(sc, platform, args.steps, args.repeats)
        print(
            f"[{platform}] physics-only {r['physics_python']:,.0f} steps/s (Python mj_step loop), "
            f"{r['physics_compiled']:,.0f} steps/s (compiled loop); closed loop "
            f"{r['closed_loop']:,.0f} steps/s -> ratio {r['closed_loop'] / r['physics_python']:.2f} "
            f"(target >= 0.50), {r['closed_loop'] / r['physics_compiled']:.2f} of the compiled loop"
        )
    car_sc = car_twin(sc)
    for platform in ("wheeled", "ideal"):
        best = {"paper": np.inf, "car": np.inf}
        for s in (sc, car_sc):
            mb.ClosedLoop(s, platform).advance(10)  # compile / load the kernels
        for round_ in range(2 * args.repeats):
            for s in (sc, car_sc) if round_ % 2 else (car_sc, sc):
                loop = mb.ClosedLoop(s, platform)
                start = time.thread_time()
                while loop.k < args.steps:
                    loop.advance(args.steps)
                best[s.model] = min(best[s.model], time.thread_time() - start)
        paper, car = (args.steps / best[m] for m in ("paper", "car"))
        iters = {s.model: _solver_iterations(s, platform, args.steps) for s in (sc, car_sc)}
        print(
            f"[{platform}] closed loop paper / car model: {paper:,.0f} / {car:,.0f} steps/s, "
            f"time per step car / paper {paper / car:.3f}; MuJoCo solver iterations per step "
            f"{iters['paper']:.2f} / {iters['car']:.2f}"
        )
    run = mb.simulate(sc, "wheeled")
    rec = run.recording
    print(
        f"[wheeled] paper scenario: {run.outcome} at t = {run.t_final:.2f} s, "
        f"{rec.physics_steps:,} steps, real-time factor {rec.real_time_factor:.1f}x "
        f"(target >= 50x); wall incl. setup and signals {run.wall_time_s:.2f} s"
    )


if __name__ == "__main__":
    main()
