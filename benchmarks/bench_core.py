"""Core speed targets (issue 2), measured side by side in one run; prints ratios.

1. One controller evaluation (n = 3, 20 ellipses, 20 rods) against one mj_step of a MuJoCo model
   holding the same robot and obstacles (target: controller ≤ mj_step), and against a
   plain-numpy evaluation of L alone (tests/reference.py; for the record).
2. Wall time of the bundled paper scenario's ODE integration (target: well under 5 s).
3. The car model's controller evaluation (issue 11) against the paper model's on the same layout
   and state (target: car / paper ≤ 1), for u alone and for the closed loop's ẋ.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

import mm_mujoco as mm
from mm_mujoco.lbcs import controller
from mm_mujoco.ode import backend as ode
from mm_mujoco.robot_models import model_of
from mm_mujoco.robot_models.car import _car_control_kernel
from mm_mujoco.scenario import scenario_to_dict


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


@njit
def _paper_in_numba(x, reps, *args):
    """reps paper-model evaluations from compiled code (as the MuJoCo loop calls it)."""
    total = 0.0
    for _ in range(reps):
        total += controller._control_kernel(x, *args)[0][0]
    return total


@njit
def _car_in_numba(x, reps, *args):
    """reps car-model evaluations from compiled code."""
    total = 0.0
    for _ in range(reps):
        total += _car_control_kernel(x, *args)[0][0]
    return total


def _python_calls(kernel, x, args, reps):
    for _ in range(reps):
        kernel(x, *args)


def car_twin(sc):
    """The scenario with the car model: the same layout and pose (the car has no ω0)."""
    raw = scenario_to_dict(sc)
    raw["robot"]["model"] = "car"
    raw["initial"]["omega"] = raw["initial"]["omega"][1:]
    return mm.load_scenario(raw)


def _car_against_paper(sc) -> None:
    """Issue 11: one car-model evaluation against one paper-model evaluation, same layout and
    pose, from Python (the ODE's calls) and from compiled code (the MuJoCo loop's). Timed in CPU
    time of this thread (time spent descheduled on a shared machine does not count); the two
    models alternate over 30 rounds and each keeps its best round."""
    car_sc = car_twin(sc)
    reps = 2000
    setups = {
        s.model: (model_of(s), model_of(s).kernel_args(s), s.initial_state.copy()) for s in (sc, car_sc)
    }
    loops = {"paper": _paper_in_numba, "car": _car_in_numba}
    cases = {
        "u from Python": lambda name, m, a, x: _python_calls(m.control_kernel, x, a, reps),
        "u in numba": lambda name, m, a, x: loops[name](x, reps, *a),
        "ẋ from Python": lambda name, m, a, x: _python_calls(m.rhs_kernel, x, a, reps),
    }
    for label, case in cases.items():
        best = {}
        for round_ in range(31):
            for name in ("paper", "car") if round_ % 2 else ("car", "paper"):
                start = time.thread_time()
                case(name, *setups[name])
                if round_:  # round 0 compiles and warms up
                    best[name] = min(best.get(name, np.inf), (time.thread_time() - start) / reps)
        print(
            f"{label:14s} paper / car model: {best['paper'] * 1e6:6.2f} / {best['car'] * 1e6:6.2f} µs"
            f"   ratio car / paper {best['car'] / best['paper']:.3f} (target ≤ 1)"
        )


def main() -> None:
    sc = mm.load_scenario()
    x = sc.initial_state.copy()
    params = sc.params
    controller.control(params, x)
    t_ctrl = _per_call(lambda: controller.control(params, x), 20000)

    import mujoco

    from mm_mujoco.sim.mjcf import build_model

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

    _car_against_paper(sc)

    walls = []
    for _ in range(3):
        run = ode.simulate(sc)
        walls.append(run.wall_time_s)
    print(
        f"paper scenario ODE: outcome {run.outcome} at t = {run.t_final:.2f} s, "
        f"wall {min(walls):.2f} s (best of 3; target well under 5 s), ratio to 5 s: {min(walls) / 5:.3f}"
    )


if __name__ == "__main__":
    main()
