"""Evasion of moving obstacles (``guidance.evade``): predict a contact, step out of the path.

The LbCS avoidance terms react to an obstacle's position only: with moving obstacles
L̇ = −Σ δ_r ν_r² + ∂L/∂t (docs/moving_obstacles.md), and a slow or resting platform is reached
before −∇EO / −∇RO has turned and driven it clear. The obstacles' motions are known functions of
t (:mod:`mm_mujoco.lbcs.motion`), so the guidance looks ahead instead:

- **threat** (:func:`threat`): over ``horizon`` s the protective discs of eqs (3)–(4) are
  carried along at their present velocities ṗ_m = ∂p_m/∂q · B(q)ν (system (2)) and every moving
  obstacle along its schedule; the clearance of a disc to a rod is |p_m − c_mk| − r_m, to an
  ellipse the lower bound (ρ − 1)·B_l − r_m with ρ² = du²/A_l² + dv²/B_l² (the ellipse scaled by
  ρ contains the disc centre on its boundary and contains the ellipse grown by (ρ − 1)B_l). A
  moving obstacle whose clearance drops below ``clearance`` within the horizon, and at least
  :data:`CLOSING` below its value now, is a threat; its time to contact is when it first does
  (linear between the samples).
- **evasion point** (:func:`evasion_point`): the platform can only drive along its heading, so the
  candidates (:func:`candidates`) are displacements of the whole robot by D (its length
  ℓ0 + Σℓk, a half or a quarter of it) along θ0 + β for β in :data:`BEARINGS` (every 15°: ahead
  and behind first, then across the heading, along a wall it faces or backs onto). Each must keep the
  platform's and the end-effector's straight lines inside the workspace and clear of the walls and
  fixed obstacles on the route's grid (no closer than r0 / r_n, or than they are now); of those, the
  one whose discs, moved there at :data:`DRIVE_SPEED` after turning at :data:`TURN_RATE`, keep the
  largest clearance to every moving obstacle over the horizon — out of the swept band — wins, if it
  beats staying on course by :data:`GAIN`.

The leg to it is the paper's problem with a fixed target (Theorem 1 holds within it), so the
evasion only chooses targets; its δ of v0 is divided by ``pull`` less where it begins near its
speed bounds (:func:`leg_pull`), and the guidance (:meth:`~mm_mujoco.guidance.legs.Legs.evade`)
ends it when the way on is clear or at its point. Everything is a function of (t, state):
deterministic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mm_mujoco.guidance.planner import Clearance, min_clearances_along
from mm_mujoco.lbcs import motion
from mm_mujoco.lbcs.kinematics import body_centres, input_matrix
from mm_mujoco.robot_models import model_of
from mm_mujoco.scenario import Scenario

# [s] the prediction's sampling: an obstacle at 0.3 m/s moves 7.5 cm between samples
SAMPLE_S = 0.25
# [m] a threat must close in at least this much over the horizon (not one passing alongside)
CLOSING = 0.1
# bearings [rad] of the evasion candidates from the platform heading (ahead first, then behind),
# then the rest of every 15°: along a wall the car faces or backs onto, or across a threat's path
# (the car turns on radii down to ρ_min = ℓ0/tan φ_max, under a metre in Table II)
BEARINGS = tuple(
    math.radians(a)
    for a in (0, 30, -30, 60, -60, 180, 150, -150, 120, -120)
    + tuple(b for b in range(-165, 181, 15) if b % 30 or abs(b) == 90)
)
# the candidates' displacements, as fractions of the robot's length ℓ0 + Σℓk
DISTANCES = (1.0, 0.5, 0.25)
# [m/s], [rad/s] the speeds the prediction assumes for an evasion: a tenth of v_max and half of
# ω_max of Table II (the guided runs drive at 2–10 % of v_max, docs/moving_obstacles.md)
DRIVE_SPEED, TURN_RATE = 0.5, 0.5
# [m] an evasion must keep this much more clearance than staying on course
GAIN = 0.25
# the fraction of its bound a speed may have at an evasion's start for the full ``pull``; from
# there to the bound the leg's divisor falls linearly to 1 (the paper's δ)
SPEED_KNEE = 0.5


@dataclass(frozen=True)
class Threat:
    """A predicted contact: which obstacle (index over ellipses then rods), when [s from now],
    the least predicted clearance [m] and the disc it comes closest to."""

    obstacle: int
    label: str
    time: float
    clearance: float
    body: int


def moving_obstacles(scenario: Scenario) -> np.ndarray:
    """Indices (ellipses first, then rods) of the obstacles that move."""
    motions = [*(scenario.ellipse_motion or ()), *(scenario.rod_motion or ())]
    return np.array([i for i, m in enumerate(motions) if m is not None], dtype=np.int64)


def label(scenario: Scenario, index: int) -> str:
    q = scenario.ellipse_center.shape[0]
    return f"ellipse {index}" if index < q else f"rod {index - q}"


def disc_motion(scenario: Scenario, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The protective discs' centres p_m (M, 2) and velocities ṗ_m (M, 2) at ``state``
    (q̇ = B(q)ν, system (2); ṗ by a forward difference of eqs (3)–(4) along q̇)."""
    n = scenario.n
    lengths = scenario.params.lengths
    q = np.ascontiguousarray(state[: n + 3], dtype=float)
    centres = body_centres(q, lengths)
    nu = np.asarray(state[model_of(scenario).nu_slice(n)], dtype=float)
    b = input_matrix(q, lengths)
    if nu.shape[0] != b.shape[1]:
        return centres, np.zeros_like(centres)
    qdot = b @ nu
    h = 1e-6
    return centres, (body_centres(q + h * qdot, lengths) - centres) / h


@dataclass(frozen=True)
class Track:
    """The moving obstacles (``which``, indices over ellipses then rods) at the prediction's times
    τ (from now, 0 to the horizon every :data:`SAMPLE_S`): their closed-form schedule, stacked
    (T, K, 2) as centres and (cos ψ, sin ψ) for ellipses, start and end for rods (the unused
    pair zero)."""

    taus: np.ndarray
    which: np.ndarray
    first: np.ndarray  # (T, K, 2) ellipse centre / rod start
    second: np.ndarray  # (T, K, 2) ellipse (cos ψ, sin ψ) / rod end


def track(scenario: Scenario, t: float, horizon: float) -> Track:
    """The :class:`Track` of the scenario's moving obstacles from t over ``horizon`` s."""
    which = moving_obstacles(scenario)
    q = scenario.ellipse_center.shape[0]
    taus = np.arange(0.0, horizon + 0.5 * SAMPLE_S, SAMPLE_S)
    first = np.zeros((taus.shape[0], which.shape[0], 2))
    second = np.zeros_like(first)
    ell, rod = which[which < q], which[which >= q] - q
    for n, tau in enumerate(taus.tolist()):
        pose = motion.scenario_poses(scenario, t + tau)
        first[n] = np.vstack([pose.ell_center[ell], pose.rod_start[rod]])
        second[n] = np.vstack([pose.ell_rotation[ell], pose.rod_end[rod]])
    order = np.concatenate([ell, rod + q])  # ellipses first, as ``which`` is
    return Track(taus, order, first, second)


def predicted(scenario: Scenario, path: Track, discs: np.ndarray) -> np.ndarray:
    """(T, M, K) clearance [m] of each protective disc (centres ``discs`` (T, M, 2) at the track's
    times) to each moving obstacle: exact for rods, the (ρ − 1)·B − r lower bound for ellipses."""
    q = scenario.ellipse_center.shape[0]
    radii = scenario.params.radii
    out = np.empty(discs.shape[:2] + (path.which.shape[0],))
    for j, i in enumerate(path.which.tolist()):
        a, b = path.first[:, j, None, :], path.second[:, j, None, :]  # (T, 1, 2)
        if i < q:
            axes = scenario.params.ell_axes[i]
            d = discs - a
            du = d[..., 0] * b[..., 0] + d[..., 1] * b[..., 1]
            dv = -d[..., 0] * b[..., 1] + d[..., 1] * b[..., 0]
            rho = np.sqrt((du / axes[0]) ** 2 + (dv / axes[1]) ** 2)
            out[..., j] = (rho - 1.0) * float(min(axes)) - radii
        else:
            seg = b - a
            lam = np.clip(np.sum((discs - a) * seg, axis=-1) / np.sum(seg * seg, axis=-1), 0.0, 1.0)
            e = discs - a - lam[..., None] * seg
            out[..., j] = np.hypot(e[..., 0], e[..., 1]) - radii
    return out


def on_course(scenario: Scenario, state: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """(T, M, 2) the discs carried along at their present velocities."""
    centres, velocity = disc_motion(scenario, state)
    return centres[None] + taus[:, None, None] * velocity[None]


def threat(scenario: Scenario, state: np.ndarray, t: float, horizon: float, margin: float) -> Threat | None:
    """The moving obstacle predicted to come within ``margin`` of a protective disc first within
    ``horizon`` s, the discs carried along at their present velocities (module doc), or None."""
    path = track(scenario, t, horizon)
    return first_threat(scenario, path, on_course(scenario, state, path.taus), margin)


def first_threat(scenario: Scenario, path: Track, discs: np.ndarray, margin: float) -> Threat | None:
    """Of the moving obstacles along ``path``, the one that comes within ``margin`` of the discs
    (T, M, 2) first, having closed in by at least :data:`CLOSING`, or None."""
    if path.which.size == 0:
        return None
    taus = path.taus
    gaps = predicted(scenario, path, discs)  # (T, M, K)
    gap = gaps.min(axis=1)  # (T, K): the nearest disc
    found: Threat | None = None
    for j in range(path.which.shape[0]):
        series = gap[:, j]
        least = float(series.min())
        if least >= margin or least > series[0] - CLOSING:
            continue
        first = int(np.argmax(series < margin))
        when = float(taus[first])
        if first > 0:  # linear between the samples either side of the crossing
            before, after = series[first - 1], series[first]
            when = float(taus[first - 1] + (before - margin) / (before - after) * SAMPLE_S)
        if found is None or when < found.time:
            body = int(np.argmin(gaps[int(np.argmin(series)), :, j]))
            index = int(path.which[j])
            found = Threat(index, label(scenario, index), when, least, body)
    return found


def resume_threat(
    scenario: Scenario, state: np.ndarray, t: float, horizon: float, margin: float, toward: np.ndarray
) -> Threat | None:
    """The first threat (:func:`first_threat`) to the robot driving on from ``state`` straight
    towards ``toward`` (the end-effector's next target) at :data:`DRIVE_SPEED`, all discs moved
    with it; None: the way on is clear over the horizon."""
    path = track(scenario, t, horizon)
    centres, _ = disc_motion(scenario, state)
    away = np.asarray(toward, dtype=float) - np.asarray(state[:2], dtype=float)
    distance = float(np.hypot(*away))
    direction = away / distance if distance > 1e-9 else np.zeros(2)
    travel = np.minimum(path.taus * DRIVE_SPEED, distance)
    return first_threat(scenario, path, centres[None] + travel[:, None, None] * direction[None, None], margin)


def leg_pull(scenario: Scenario, state: np.ndarray, pull: float) -> float:
    """The divisor of the drive's δ for an evasion leg begun at ``state``: ``pull`` while every
    speed is within :data:`SPEED_KNEE` of its bound, falling linearly to 1 (the paper's δ) as the
    fastest one, |ν_r|/ν_max_r, reaches its bound. A leg begun at its speed bounds near its target
    would bring F → 0 with U small, where the term F·β/U of L = F(1 + Φ) + ½|ν|² no longer holds U off
    zero; the paper's δ settles the speeds to −G/δ first. Fixed for the leg (Theorem 1 holds for
    any δ > 0)."""
    model = model_of(scenario)
    nu = np.asarray(state[model.nu_slice(scenario.n)], dtype=float)
    bounds = np.asarray(model.nu_bounds(scenario), dtype=float)
    fastest = float(np.max(np.abs(nu) / bounds))
    share = min(1.0, max(0.0, (1.0 - fastest) / (1.0 - SPEED_KNEE)))
    return 1.0 + (pull - 1.0) * share


@dataclass(frozen=True)
class Candidate:
    """An admissible evasion: the whole robot moved by ``move`` (``distance`` [m] along the
    platform heading turned by ``bearing`` [rad]), the end-effector's target ``aim``."""

    bearing: float
    distance: float
    move: np.ndarray
    aim: np.ndarray


def candidates(scenario: Scenario, grid: Clearance, state: np.ndarray, reach: float) -> list[Candidate]:
    """The displacements by each of :data:`DISTANCES` × (ℓ0 + Σℓk) along θ0 + β for β in
    :data:`BEARINGS` whose platform-centre and end-effector lines stay inside the workspace and
    clear of the walls and fixed obstacles on the route's grid (no closer than r0 / r_n, or than
    they are now), in that order; the aim is ``reach`` beyond the moved end-effector."""
    radii = scenario.params.radii
    centres, _ = disc_motion(scenario, state)
    ee, centre = np.asarray(state[:2], dtype=float), centres[0]
    workspace = scenario.workspace
    now = min_clearances_along(grid, [[centre.tolist()], [ee.tolist()]])
    need = (min(float(radii[0]), now[0]), min(float(radii[-1]), now[1]))
    heading = float(state[2])
    full = float(np.sum(scenario.params.lengths))
    found = []
    for distance in (fraction * full for fraction in DISTANCES):
        for bearing in BEARINGS:
            direction = np.array([math.cos(heading + bearing), math.sin(heading + bearing)])
            move = distance * direction
            aim = ee + (distance + reach) * direction
            if not all(np.all(p > 0) and np.all(p < workspace) for p in (centre + move, aim)):
                continue
            lines = [[centre.tolist(), (centre + move).tolist()], [ee.tolist(), aim.tolist()]]
            if any(c < n for c, n in zip(min_clearances_along(grid, lines), need, strict=True)):
                continue
            found.append(Candidate(bearing, distance, move, aim))
    return found


def evasion_point(
    scenario: Scenario, grid: Clearance, state: np.ndarray, t: float, horizon: float, reach: float
) -> tuple[np.ndarray, float, float] | None:
    """(end-effector target, predicted least clearance there, staying on course) of the best
    evasion (module doc), or None when no candidate is clear or beats staying by :data:`GAIN`.
    The target is the end-effector moved by the displacement plus ``reach`` along it (the leg
    hands over ``reach`` short of its target: where the robot has moved by the displacement)."""
    centres, _ = disc_motion(scenario, state)
    path = track(scenario, t, horizon)
    taus = path.taus
    best: tuple[float, np.ndarray] | None = None
    for option in candidates(scenario, grid, state, reach):
        turn = min(abs(option.bearing), abs(math.pi - abs(option.bearing))) / TURN_RATE
        share = np.clip((taus - turn) / (option.distance / DRIVE_SPEED), 0.0, 1.0)
        discs = centres[None] + share[:, None, None] * option.move[None, None]
        score = float(predicted(scenario, path, discs).min())
        if best is None or score > best[0]:
            best = (score, option.aim)
    stay = float(predicted(scenario, path, on_course(scenario, state, taus)).min())
    if best is None or best[0] < stay + GAIN:
        return None
    return best[1], best[0], stay
