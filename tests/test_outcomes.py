"""Outcomes have one home: names, rules, descriptions, batch failures and colours."""

import json

import numpy as np
from helpers import chain_config

import mm_mujoco as mm
from mm_mujoco import outcomes
from mm_mujoco.outcomes import Outcome


def test_outcomes_are_plain_strings_in_text_and_json():
    assert Outcome.REACHED == "reached"
    assert f"{Outcome.CONSTRAINT_VIOLATION}" == "constraint_violation"
    assert json.dumps({"outcome": Outcome.TIMEOUT_WALL}) == '{"outcome": "timeout_wall"}'


def test_every_outcome_has_a_description_and_its_own_colour():
    assert set(outcomes.DESCRIPTIONS) == set(Outcome) == set(outcomes.COLOURS)
    assert len(set(outcomes.COLOURS.values())) == len(Outcome)
    assert outcomes.colour("not an outcome") == outcomes.UNKNOWN_COLOUR
    assert [o for o in Outcome if outcomes.is_failure(o)] == [Outcome.ERROR, Outcome.TIMEOUT_WALL]


def test_the_crawl_rule_needs_a_full_window_slower_than_the_rate():
    n = outcomes.CRAWL_STEPS
    assert outcomes.crawled([0.0] * n, 1e4) is None  # a window of n + 1 step ends is not full yet
    assert outcomes.crawled(np.linspace(0.0, 0.1, n + 1), 1e4) is None  # n steps per 0.1 s: the limit
    ending = outcomes.crawled(np.linspace(5.0, 5.05, n + 1), 1e4)
    assert ending is not None and ending.outcome == Outcome.CRAWLED and "t = 5.05 s" in ending.message


def test_a_slow_state_outside_the_target_with_a_pull_goes_on():
    sc = mm.load_scenario(chain_config(3))
    rest = sc.initial_state.copy()
    rest[sc.n + 3 :] = 0.0  # at rest at the start: G/δ is far from 0, so not stalled
    assert outcomes.at_rest(sc, rest)
    assert outcomes.classify(sc, rest, np.ones(5)) is None


def test_backend_rules_name_the_outcome_and_the_time():
    assert outcomes.contact(["link3 – rod0"], 1.25) == (
        Outcome.COLLISION,
        "contact link3 – rod0 at t = 1.250 s",
    )
    assert outcomes.mujoco_warning(["mjWARN_BADQACC ×1"], 2.0).outcome == Outcome.DIVERGED
    assert outcomes.non_finite(3.0) == (Outcome.DIVERGED, "non-finite state at t = 3 s")
    assert "solver failed at t = 4" in outcomes.solver_failure(4.0, "step size too small").message
