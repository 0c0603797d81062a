"""Default settings keep today's behaviour bit for bit: sha256 of each bundled run's ``state``.

The hashes were measured on the team machine (x86-64, the project venv) before the issue 9
refactor; a refactor that changes any bit of a bundled trajectory fails here. Another CPU or
numerical library build may legitimately differ in the last bits: re-pin there, never to
hide a change made here.
"""

import hashlib

import pytest

import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.config.load import bundled_config_path

ODE_HASHES = {
    "paper_3mm": "b0a257f4dac75ce265b7887e82368fa713a09f09352363d3def27ac621a5dd7d",
    "obstacle_free": "f131ab8595643905c76cd85315baf052a5d0908f71a54e3b200ae6514b03e62d",
    "five_link": "6c2acf538354ddea6ba2b83116a9fba352022992433721a296e83bfe3415067b",
}
MUJOCO_HASHES = {  # paper_3mm, full run (t_max 600 s; both reach the target near t = 95 s)
    "wheeled": "4206c4c473237b0455317641399e193bdf6d3bfc595b8b158c5fd0094718dfe1",
    "ideal": "72cec989d7b05d608fa86fcc028461b3d68ff2f095331cf9d7eda12a6d76d01c",
}


def _digest(run) -> str:
    return hashlib.sha256(run.state.tobytes()).hexdigest()


@pytest.mark.parametrize("name", sorted(ODE_HASHES))
def test_bundled_ode_state_is_bit_identical(name):
    scenario = mm.load_scenario(bundled_config_path(f"{name}.yaml"))
    run = api.simulate(scenario, "ode")
    assert run.outcome == "reached"
    assert _digest(run) == ODE_HASHES[name]


@pytest.mark.parametrize("platform", sorted(MUJOCO_HASHES))
def test_paper_mujoco_state_is_bit_identical(platform):
    run = api.simulate(mm.load_scenario(), "mujoco", platform=platform)
    assert run.outcome == "reached"
    assert _digest(run) == MUJOCO_HASHES[platform]
