"""Core speed targets (issue 2), measured side by side in one run; prints ratios.

1. One controller evaluation (n = 3, 20 ellipses, 20 rods) against one mj_step of a MuJoCo model
   holding the same robot and obstacles (target: controller ≤ mj_step), and against a
   plain-numpy evaluation of L alone (tests/reference.py; for the record).
2. Wall time of the bundled paper scenario's ODE integration (target: well under 5 s).
"""

from __future__ import annotations

import time

import numpy as np

import mm_mujoco as mm
from mm_mujoco import controller, ode


def _per_call(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(repeats):
            fn()
        best = min(best, (time.perf_counter() - start) / repeats)
    return best


def _numpy_controller(sc):
    """L alone from tests/reference.py (plain numpy, a loop over obstacles), for the record."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from reference import lyapunov

    x = sc.initial_state.copy()
    eye = np.eye(x.size) * 1e-6

    def evaluate():
        # L plus its gradient the naive way would need 2(2n+5) evaluations; count one L evaluation
        return lyapunov(sc, x + eye[0])

    return evaluate


def main() -> None:
    sc = mm.load_scenario()
    x = sc.initial_state.copy()
    params = sc.params
    controller.control(params, x)
    t_ctrl = _per_call(lambda: controller.control(params, x), 20000)

    import mujoco

    from mm_mujoco.mjcf import build_model

    model = mujoco.MjModel.from_xml_string(build_model(sc, "wheeled").to_xml_string(), {})
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    t_step = _per_call(lambda: mujoco.mj_step(model, data), 5000)
    t_numpy = _per_call(_numpy_controller(sc), 200)

    print(f"controller evaluation (numba):      {t_ctrl * 1e6:8.2f} µs")
    print(f"mj_step, same robot + 40 obstacles: {t_step * 1e6:8.2f} µs")
    print(f"numpy reference L, no gradient:     {t_numpy * 1e6:8.2f} µs")
    print(f"ratio controller / mj_step:         {t_ctrl / t_step:8.3f}   (target ≤ 1)")
    print(f"ratio numpy-reference L / numba u:  {t_numpy / t_ctrl:8.1f}")

    walls = []
    for _ in range(3):
        run = ode.simulate(sc)
        walls.append(run.wall_time_s)
    print(f"paper scenario ODE: outcome {run.outcome} at t = {run.t_final:.2f} s, "
          f"wall {min(walls):.2f} s (best of 3; target well under 5 s), ratio to 5 s: {min(walls) / 5:.3f}")


if __name__ == "__main__":
    main()
