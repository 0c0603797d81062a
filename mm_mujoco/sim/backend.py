"""The MuJoCo backend: the Theorem 1 controller closing the loop on simulated physics.

:func:`simulate` runs :class:`~mm_mujoco.sim.loop.ClosedLoop` (the compiled loop: state
read-out, controller, actuation, recording) from the scenario's initial state until an outcome,
and assembles the Run. How the platform turns u into actuator commands is the platform's
(:mod:`mm_mujoco.sim.platforms`: ``ideal`` by inverse dynamics with the no-sideslip constraint held
exactly, ``wheeled`` through a reference model, Ackermann steering, rear-wheel torques and arm
velocity servos).

Outcomes by the rules of :mod:`mm_mujoco.outcomes` (:func:`~mm_mujoco.outcomes.classify`, and
the MuJoCo ones: a physical robot–obstacle or robot–wall contact is a collision, a MuJoCo
warning or a non-finite state a divergence); each is recorded with its time, never raised.
Python takes over from the kernel only for a possible outcome, a callback (``on_sample`` at
every sample, ``progress`` every 50 samples) or the end.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import cast

import mujoco

from mm_mujoco.guidance.legs import Legs
from mm_mujoco.outcomes import Ending, Outcome, Rules, contact, mujoco_warning, non_finite
from mm_mujoco.runs.results import Run
from mm_mujoco.runs.rundir import write_atomic
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim.loop import (
    CHECK,
    CONTACT,
    HANDOVER,
    NONFINITE,
    SAMPLE,
    WARNING,
    ClosedLoop,
    load_physics,
    resolve_platform,
)
from mm_mujoco.sim.platforms import Platform
from mm_mujoco.sim.recording import MujocoRecording

__all__ = [
    "CHECK",
    "CONTACT",
    "HANDOVER",
    "NONFINITE",
    "SAMPLE",
    "WARNING",
    "ClosedLoop",
    "load_physics",
    "simulate",
    "write_model_xml",
]
PROGRESS_EVERY = 50  # samples between progress() calls


def write_model_xml(scenario: Scenario, path: str | Path, platform: Platform | str | None = None) -> None:
    """Write one self-contained MJCF file that loads with ``mujoco.MjModel.from_xml_path``
    (compiled first: a model MuJoCo refuses is a ConfigError and nothing is written)."""
    from mm_mujoco.sim.mjcf import compile_xml, model_xml

    xml = model_xml(scenario, resolve_platform(scenario, platform))
    compile_xml(xml)
    write_atomic(path, xml)


def simulate(
    scenario: Scenario,
    platform: Platform | str | None = None,
    *,
    progress: Callable[[float], None] | None = None,
    on_sample: Callable[[int, float, mujoco.MjModel, mujoco.MjData], None] | None = None,
) -> Run:
    """Run the closed loop in MuJoCo from the scenario's initial state until an outcome.

    Args:
        scenario: the resolved scenario (``scenario.mujoco`` holds the physical settings).
        platform: ``wheeled`` or ``ideal``; None takes ``scenario.mujoco.platform``.
        progress: called with the simulated time [s] now and then.
        on_sample: ``on_sample(i, t, model, data)`` after sample i is recorded, with mjData at
            that instant (``mj_forward`` on the recorded ``qpos`` reproduces the scene).

    Returns:
        A Run with backend ``mujoco``: samples every ``sim.output_dt`` of simulated time (plus
        the final instant), the state read from mjData, u/L/L̇/minima at those states, and the
        extra arrays ``qpos``, ``qvel``, ``ctrl``, ``u_applied`` (the accelerations commanded),
        ``contacts`` (robot–environment contacts), ``lateral_slip``
        (rear axle, [m/s]), ``saturated`` (per actuator: at its torque limit, or a steering
        servo rate-limited), and for ``wheeled`` ``nu_ref`` (v_ref, ω_ref) and ``steer`` (the
        bicycle steering angle [rad]). The summary adds ``platform``, ``physics_steps``,
        ``real_time_factor`` (simulated over loop wall time, callbacks excluded),
        ``saturation_fraction`` (steps with any actuator saturated), ``saturation_by_actuator``,
        ``max_lateral_slip`` [m/s], ``max_slip_ratio`` (slip/speed above 0.1 m/s),
        ``max_contacts``, ``controller_evaluations_per_step`` and for ``wheeled``
        ``turn_limited_fraction`` (steps with ω_ref clamped to the car's tightest turn).
        ``startup_wall_s`` is the wall time before the first step (the model compiled, the
        numba kernels compiled or loaded from their cache), ``simulation_wall_s`` the rest.
    """
    start_wall = time.perf_counter()
    loop = ClosedLoop(scenario, platform)
    legs = Legs.of(scenario, rules_type=_Watch)
    _follow(loop, legs)
    legs.warm_up()
    h = scenario.mujoco.timestep
    k_max = round(scenario.sim.t_max / h)
    sps = int(loop.status["per_sample"])
    # return to Python at every sample only for a callback or a guided leg that watches them (a
    # waypoint in sight, the patience rule); progress every PROGRESS_EVERY samples
    every_sample = on_sample is not None or legs.watches_samples
    stride = sps if every_sample else sps * PROGRESS_EVERY
    ending: Ending | None = None
    callback_wall, loop_start, next_return, reported = 0.0, None, 0, 0
    while ending is None:
        code = loop.advance(min(next_return, k_max, _replan_step(scenario, legs)))
        if loop_start is None:  # exclude the kernel's first-call compilation
            loop_start = time.perf_counter()
        k = loop.k
        t = k * h
        if code == WARNING:  # MuJoCo has reset mjData: the last recorded sample stays the last
            ending = mujoco_warning(loop.warnings(), (k + 1) * h)
            if loop.samples == 0:
                loop.reset_to_initial()
                loop.record_now()
            break
        ending = _ending(scenario, loop, legs, code, k >= k_max)
        if legs.is_final and on_sample is None:
            stride = sps * PROGRESS_EVERY  # the final leg looks for no waypoint in sight
        if ending is not None:
            loop.record_now()
        if k >= next_return:
            next_return += stride
        mark = time.perf_counter()
        if on_sample is not None:
            for i in range(reported, loop.samples):
                on_sample(i, float(loop.recording.t[i]), loop.model, loop.data)
            reported = loop.samples
        if progress is not None and (ending is not None or k % (sps * PROGRESS_EVERY) == 0):
            progress(t)
        callback_wall += time.perf_counter() - mark
    loop_wall = time.perf_counter() - (loop_start or start_wall) - callback_wall
    run = _finish(scenario, loop, legs, ending, loop_wall, start_wall)
    run.startup_wall_s = (loop_start or start_wall) - start_wall
    return run


def _replan_step(scenario: Scenario, legs: Legs) -> int:
    """The first step at or past the next ``guidance.replan`` or ``guidance.evade`` check (moving
    obstacles; else never), so the guidance looks when the ODE backend's would (the first step end
    past it)."""
    if not scenario.moving:
        return 2**62
    every = scenario.guidance.replan
    dues = [] if every <= 0.0 or legs.is_final else [every * (len(legs.replans) + 1)]
    if scenario.guidance.evade is not None:
        dues.append(legs.evade_due)
    if not dues:
        return 2**62
    h = scenario.mujoco.timestep
    due = min(dues)
    k = math.ceil(due / h)
    return k if k * h >= due else k + 1


def _follow(loop: ClosedLoop, legs: Legs) -> None:
    """Point the loop at the active leg: its target and δ, and HANDOVER returns on intermediate legs."""
    loop.set_leg(legs.leg_scenario())
    # the final leg ends as the paper's; an evasion leg resumes by Legs.evade
    own = legs.is_final or legs.active in legs.evade_legs
    loop.status["handover_radius"] = 0.0 if own else legs.scenario.guidance.switch_radius


class _Watch(Rules):
    """The outcome rules over the kernel's CHECK returns: a physics step the kernel did not flag
    (between two returns) could not end the run, so it breaks a stall's hold."""

    def __init__(self, scenario: Scenario) -> None:
        super().__init__(scenario)
        self.last_k = -2

    def check_step(self, k: int, t: float, state, minima, args: tuple | None = None) -> Outcome | None:
        if k != self.last_k + 1:
            self.interrupt()
        self.last_k = k
        return self.check(t, state, minima, args)


def _ending(scenario: Scenario, loop: ClosedLoop, legs: Legs, code: int, at_t_max: bool) -> Ending | None:
    """How the run ends after the kernel returned ``code`` (None: go on); message "" to describe.

    A guided run hands over to its next leg here (:meth:`~mm_mujoco.guidance.legs.Legs.step_end`
    with the active leg's rules, ``legs.rules``; the kernel flags every state those could end)."""
    t = loop.k * scenario.mujoco.timestep
    if code == CONTACT:
        return contact(loop.contact_names(), t)
    if code == NONFINITE:
        return non_finite(t)
    outcome = None
    if code == CHECK or at_t_max:
        minima = loop.robot.family_minima(loop.avoid_args, loop.state)
        rules = cast(_Watch, legs.rules)  # Legs.of(rules_type=_Watch)
        # moving obstacles: the stall rule's G with the obstacles where they are now
        args = loop.posed_args(legs.leg_scenario()) if scenario.moving else None
        outcome = rules.check_step(loop.k, t, loop.state, minima, args)
    ending, next_leg = legs.step_end(loop.state, t, outcome)
    pose = loop.obstacle_poses()
    if ending is None and not next_leg and pose is not None:
        next_leg = legs.replan(t, loop.state.copy(), pose)
    if next_leg:
        _follow(loop, legs)
    if ending is None and at_t_max:
        ending = Ending(Outcome.TIMEOUT, "")
    return ending


def _finish(scenario, loop, legs, ending, loop_wall, start_wall) -> Run:
    count = loop.samples
    rec = loop.recording
    states = rec.state[:count].copy()
    times = rec.t[:count].copy()
    u, lyap, ldot, minima, *moving = legs.signals(times, states)
    extra = legs.arrays(times) | loop.mocap_arrays()
    if moving:  # ∂L/∂t of the obstacles' motion (docs/moving_obstacles.md), as the ODE's
        extra["dLdt_obstacles"] = moving[0]
    outcome, message = ending
    steps = loop.steps
    h = scenario.mujoco.timestep
    arrays = loop.arrays()
    platform = loop.platform
    recording = MujocoRecording(
        platform=platform.name,
        **{name: arrays.pop(name) for name in MujocoRecording.SAMPLE_ARRAYS},
        platform_arrays=platform.recording_type(**arrays),
        timestep=h,
        control_every=scenario.mujoco.control_every,
        physics_steps=steps,
        real_time_factor=steps * h / loop_wall if loop_wall > 0 else None,
        **loop.summary_counts(),
        max_contacts=int(rec.contacts[:count].max()),
        platform_summary=platform.summary(loop, steps),
    )
    return Run(
        scenario=scenario,
        backend="mujoco",
        outcome=outcome,
        t=times,
        state=states,
        u=u,
        L=lyap,
        Ldot=ldot,
        minima=minima,
        wall_time_s=time.perf_counter() - start_wall,
        message=message,
        recording=recording,
        extra_arrays=extra,
        extra_summary=legs.summary(),
    ).described()
