"""``guidance.evade`` end to end on the ODE: a rod sweeping down onto a robot that starts at rest by
the bottom wall pins it there (a collision) without the evasion, and the run arrives with it."""

from __future__ import annotations

from helpers import wall_scene

import mm_mujoco as mm
from mm_mujoco.ode import backend as ode


def test_the_evasion_turns_a_collision_into_an_arrival():
    hit = ode.simulate(wall_scene(evade=False))
    assert hit.outcome == "collision" and "rod 0" in hit.message, hit.message
    assert "evasions" not in hit.extra_summary
    run = ode.simulate(wall_scene(evade=True))
    assert run.outcome == "reached", run.message
    evasions = run.extra_summary["evasions"]
    assert evasions and all(e["obstacle"] == "rod 0" for e in evasions)
    # the first evasion comes before the contact the run without it had
    assert evasions[0]["t"] < hit.t[-1] and evasions[0]["time_to_contact"] > 0.0
    assert all(e["evaded_clearance"] >= e["course_clearance"] + 0.25 for e in evasions)
    legs = run.extra_summary["evade_legs"]
    assert len(legs) == len(evasions) and run.extra_summary["legs"] > len(wall_scene(True).guidance.waypoints)


def test_with_no_moving_obstacle_the_evasion_changes_no_array():
    fixed = {
        "obstacles": {"rods": [{"start": [12.0, 2.0], "end": [12.0, 6.0]}]},
        "guidance": {"mode": "route"},
        "sim": {"t_max": 20.0},
    }
    plain = ode.simulate(mm.load_scenario(fixed))
    fixed["guidance"]["evade"] = {"horizon": 6.0}
    run = ode.simulate(mm.load_scenario(fixed))
    assert run.outcome == plain.outcome and run.extra_summary["evasions"] == []
    for name in ("t", "state", "u", "L", "Ldot", "minima"):
        assert getattr(run, name).tobytes() == getattr(plain, name).tobytes(), name
    assert run.extra_arrays.keys() == plain.extra_arrays.keys()
    assert all(run.extra_arrays[k].tobytes() == plain.extra_arrays[k].tobytes() for k in run.extra_arrays)
