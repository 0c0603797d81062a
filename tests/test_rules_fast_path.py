"""The outcome rules' per-step shortcut (a moving state inside D(L)) says "go on" only where
:func:`mm_mujoco.outcomes.classify` does, and does so for every moving state it judges (both models)."""

import numpy as np
import pytest
from helpers import random_legal_states

import mm_mujoco as mm
from mm_mujoco import outcomes
from mm_mujoco.config.load import bundled_config_path
from mm_mujoco.robot_models import model_of


@pytest.mark.parametrize("config", ["paper_3mm.yaml", "car_guided.yaml"])
def test_the_shortcut_goes_on_only_where_classify_does(config):
    scenario = mm.load_scenario(bundled_config_path(config))
    rules = outcomes.Rules(scenario)
    nu = model_of(scenario).nu_slice(scenario.n)
    family_minima = model_of(scenario).family_minima
    avoid_args = model_of(scenario).avoidance_args(model_of(scenario).kernel_args(scenario))
    states = []
    for x in random_legal_states(scenario, 40, seed=8):
        rest = x.copy()
        rest[nu] = 0.0  # at rest: classify looks further
        slow = x.copy()
        slow[nu] = 0.5 * scenario.sim.speed_tol
        bad = x.copy()
        bad[3] = np.nan
        states += [x, rest, slow, bad]
    seen = set()
    for x in states:
        minima = family_minima(avoid_args, x)
        for m in (minima, np.where(np.arange(5) == 2, 0.0, minima), np.full(5, np.nan)):
            goes_on = rules._moving_on(x, m)
            assert not goes_on or outcomes.classify(scenario, x, m) is None
            if outcomes.classify(scenario, x, m) is None and not np.isnan(m).any():
                assert goes_on or outcomes.at_rest(scenario, x)  # else: where classify looks further
            seen.add(goes_on)
    assert seen == {True, False}
