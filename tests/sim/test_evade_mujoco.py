"""``guidance.evade`` in the MuJoCo loop: the kernel returns to Python at the first physics step at
or past each evasion check, as the ODE looks at the first step end past it; an evasion leg has no
hand-over radius in the kernel (it resumes by the guidance's own rule)."""

from __future__ import annotations

import mm_mujoco as mm
from mm_mujoco.guidance.legs import Legs
from mm_mujoco.sim import backend as sim


def scene(evade: dict | None):
    rod = {"start": [12.0, 2.0], "end": [12.0, 6.0], "motion": {"type": "linear", "velocity": [-0.2, 0.0]}}
    guidance = {"mode": "route", **({} if evade is None else {"evade": evade})}
    return mm.load_scenario({"obstacles": {"rods": [rod]}, "guidance": guidance})


def test_the_loop_returns_at_each_evasion_check():
    sc = scene({"every": 0.3})
    legs = Legs.of(sc)
    h = sc.mujoco.timestep
    assert sim._replan_step(sc, legs) == 0  # the first check at t = 0
    legs.evade_due = 0.3
    k = sim._replan_step(sc, legs)
    assert k * h >= 0.3 and (k - 1) * h < 0.3
    assert sim._replan_step(scene(None), Legs.of(scene(None))) == 2**62  # no evasion, no replan: never
