"""Per-run signals the fidelity measurement works on (:mod:`mm_mujoco.fidelity.measure`): a run's finite
:class:`Track` and its per-sample MuJoCo indicators (commanded steering, standstill, slip,
saturation per actuator, contact) with the physics summary. Actuator names come from the
platform object (:attr:`mm_mujoco.sim.recording.MujocoRecording.actuators`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from mm_mujoco.fidelity import metrics
from mm_mujoco.fidelity.result import Physics
from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.robot_models import model_of
from mm_mujoco.runs.results import Run, finite_or_none
from mm_mujoco.scenario import Scenario

if TYPE_CHECKING:
    from mm_mujoco.sim.recording import MujocoRecording

STANDSTILL_SPEED = 0.05  # [m/s] |v0| below this counts as v0 ≈ 0


@dataclass(frozen=True)
class Track:
    """The finite prefix of a run: times, states, end-effector, platform centre p_0, heading θ0."""

    t: np.ndarray
    state: np.ndarray
    ee: np.ndarray
    centre: np.ndarray
    heading: np.ndarray


def track(run: Run) -> Track:
    """The run up to its first non-finite state (a diverged run's end is left out)."""
    finite = np.all(np.isfinite(run.state), axis=1)
    count = int(np.argmin(finite)) if not finite.all() else finite.size
    count = max(count, 1)  # a run always has its initial state
    state = run.state[:count]
    return Track(
        t=run.t[:count], state=state, ee=state[:, :2], centre=platform_centres(run.scenario, state),
        heading=np.unwrap(state[:, 2]),  # a backend may report θ0 wrapped to (−π, π]
    )  # fmt: skip


def platform_centres(scenario: Scenario, states: np.ndarray) -> np.ndarray:
    """(T, 2) platform centre p_0 (eq. 3) at each state."""
    n, lengths = scenario.n, scenario.lengths
    return np.array([body_centres(np.ascontiguousarray(s[: n + 3]), lengths)[0] for s in states])


def wrap(angle: np.ndarray) -> np.ndarray:
    return (np.asarray(angle) + math.pi) % (2 * math.pi) - math.pi


def commanded_speeds(scenario: Scenario, states: np.ndarray, targets: np.ndarray | None = None) -> np.ndarray:
    """(T, 2) the platform speeds (v0, ω0) the controller drives towards at each state, −G/δ
    (towards each sample's active target for a guided run, ``targets`` (T, 2)).

    ν̇ = −(δ∘ν + G)/g (Theorem 1) relaxes ν to −G/δ; the wheeled backend's reference model
    filters towards the same value before clamping ω_ref to the turn limit, so this is the
    commanded yaw rate the steering would have to realise.
    """
    params = scenario.params
    model = model_of(scenario)
    out = np.empty((states.shape[0], 2))
    for i, state in enumerate(states):
        leg = params if targets is None else params._replace(target=targets[i])
        out[i] = model.commanded_platform_speeds(scenario, model.kernel_args(scenario, leg), state)
    return out


def _extra(run: Run, name: str, count: int) -> np.ndarray | None:
    values = run.extras().get(name)
    return None if values is None else np.asarray(values)[:count]


def signals_of(run: Run, tr: Track) -> dict[str, Any]:
    """Per-sample indicators on the run's samples (None where the backend does not record one)."""
    sc, count = run.scenario, tr.t.size
    commanded = commanded_speeds(sc, tr.state, _extra(run, "target", count))
    slip = _extra(run, "lateral_slip", count)
    saturated = _extra(run, "saturated", count)
    contacts = _extra(run, "contacts", count)
    by_actuator = None if saturated is None else saturated.reshape(count, -1).astype(bool)
    return {
        "turn": metrics.steering_beyond(commanded[:, 0], commanded[:, 1], sc.platform_length, sc.phi_max),
        "standstill": np.abs(tr.state[:, sc.n + 3]) < STANDSTILL_SPEED,
        "slip": None if slip is None else np.abs(slip.astype(float)),
        "saturated_by": by_actuator,
        "saturated": None if by_actuator is None else by_actuator.any(axis=1),
        "actuators": _actuator_names(run, None if by_actuator is None else by_actuator.shape[1]),
        "contact": None if contacts is None else contacts.astype(float) > 0,
    }


def _actuator_names(run: Run, count: int | None) -> list[str]:
    """Actuator names in column order, from the run's platform object (generic names for a run
    whose saturation columns do not match its platform's actuators)."""
    if count is None:
        return []
    names = list(cast("MujocoRecording", run.recording).actuators) if run.recording is not None else []
    return names if len(names) == count else [f"actuator {a}" for a in range(count)]


def physics_summary(run: Run, tr: Track, signals: Mapping[str, Any]) -> Physics:
    """Slip, saturation and contact of a MuJoCo run; the backend's per-physics-step counts
    (``turn_limited_fraction``: the wheeled reference model clamped ω_ref) passed through."""
    t = tr.t
    slip, sat, contact = signals["slip"], signals["saturated"], signals["contact"]
    own = {} if run.recording is None else cast("MujocoRecording", run.recording).platform_summary
    return Physics(
        lateral_slip_max=None if slip is None else float(slip.max()),
        lateral_slip_rms=None if slip is None else metrics.time_rms(t, slip),
        saturation_fraction=None if sat is None else metrics.time_fraction(t, sat),
        saturation_by_actuator=(None if sat is None else {
            name: metrics.time_fraction(t, signals["saturated_by"][:, a])
            for a, name in enumerate(signals["actuators"])}),
        turn_limited_fraction=finite_or_none(own.get("turn_limited_fraction")),
        contact_samples=None if contact is None else int(np.count_nonzero(contact)),
        platform=run.platform,
    )  # fmt: skip
