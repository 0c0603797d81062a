import os

import pytest
from helpers import (  # noqa: F401  (fixtures use them; older tests import them from here)
    assert_lyapunov_recomputed_and_monotone_per_leg,
    central_gradient,
    chain_config,
    leg_index,
    random_legal_states,
)

import mm_mujoco as mm


def pytest_configure(config):
    # Dask's distributed logs every scheduler/worker start and stop at INFO: dozens of lines shown
    # with any failure of a Dask test. dask.config reads this at its import (after this hook).
    os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")


@pytest.fixture(scope="session")
def paper_scenario():
    return mm.load_scenario()


@pytest.fixture(scope="session", params=[1, 3, 6], ids=lambda n: f"n{n}")
def cluttered(request):
    """n-link robots among Table II random obstacles."""
    n = request.param
    return mm.load_scenario(chain_config(n, obstacles={"random": {"seed": 3, "ellipses": 20, "rods": 20}}))
