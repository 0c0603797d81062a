"""The Lyapunov domain D(L) of a scenario's model: why a state is outside it, in words."""

from __future__ import annotations

import numpy as np

from mm_mujoco.errors import DomainError
from mm_mujoco.lbcs.potentials import body_name
from mm_mujoco.robot_models.registry import get_model
from mm_mujoco.scenario import Scenario


def domain_violations(scenario: Scenario, state: np.ndarray) -> list[str]:
    """Human-readable reasons a state is outside D(L) (empty when every avoidance function > 0)."""
    model = get_model(scenario.model)
    values = model.avoidance(scenario, state)
    reasons: list[str] = []
    wall_names = ("left", "lower", "right", "upper")
    for m, k in zip(*np.nonzero(values["W"] <= 0), strict=True):
        reasons.append(f"{body_name(m)} touches the {wall_names[k]} wall (W = {values['W'][m, k]:.3g})")
    for m, l in zip(*np.nonzero(values["EO"] <= 0), strict=True):
        reasons.append(f"{body_name(m)} overlaps ellipse {l} (EO = {values['EO'][m, l]:.3g})")
    for m, k in zip(*np.nonzero(values["RO"] <= 0), strict=True):
        reasons.append(f"{body_name(m)} overlaps rod {k} (RO = {values['RO'][m, k]:.3g})")
    n = scenario.n
    labels = model.singularity_labels(n)
    reasons.extend(labels[i] for i in np.nonzero(values["S"] <= 0)[0])
    names = model.nu_labels(n)
    bounds = model.nu_bounds(scenario)
    for r in np.nonzero(values["U"] <= 0)[0]:
        reasons.append(f"|{names[r]}| must be < {bounds[r]:.4g}")
    return reasons


def check_initial_domain(scenario: Scenario) -> None:
    """Raise DomainError when the initial state is outside the Lyapunov domain D(L)."""
    reasons = domain_violations(scenario, scenario.initial_state)
    if reasons:
        more = f" (and {len(reasons) - 1} more)" if len(reasons) > 1 else ""
        raise DomainError(f"initial: state outside the Lyapunov domain: {reasons[0]}{more}")
