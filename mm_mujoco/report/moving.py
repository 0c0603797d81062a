"""Moving obstacles in the figures: their tracks in Fig. 2, the distance to the nearest moving one.

The obstacles' poses come from their motion (:mod:`mm_mujoco.lbcs.motion`), pure functions of t, so
any run folder reproduces them from its ``scenario.yaml``.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse

from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.lbcs.motion import scenario_poses
from mm_mujoco.runs.results import Run
from mm_mujoco.scenario import Scenario

DISTANCE_FILE = "moving_distance.png"
TRACK_POINTS = 400  # samples of each obstacle's track
_OUTLINE = 72  # points of an ellipse's outline for its distance (error ≤ A(1 − cos(π/72)) ≈ 1e-3 A)


def moving_indices(scenario: Scenario) -> tuple[list[int], list[int]]:
    """The moving ellipses and rods (indices)."""
    ell = [i for i, m in enumerate(scenario.ellipse_motion) if m is not None]
    rod = [k for k, m in enumerate(scenario.rod_motion) if m is not None]
    return ell, rod


def track_poses(scenario: Scenario, t_end: float, points: int = TRACK_POINTS) -> list:
    """The obstacles' poses (lbcs.motion.ObstaclePoses) at ``points`` times evenly over [0, t_end]."""
    return [scenario_poses(scenario, t) for t in np.linspace(0.0, t_end, points)]


def reference_points(scenario: Scenario, t: float) -> np.ndarray:
    """(M, 2) each moving obstacle's reference point (an ellipse's centre, a rod's midpoint) at t,
    moving ellipses first, then moving rods (:func:`moving_indices`)."""
    ell, rod = moving_indices(scenario)
    pose = scenario_poses(scenario, t)
    mids = 0.5 * (pose.rod_start[rod] + pose.rod_end[rod])
    return np.concatenate([pose.ell_center[ell], mids]).reshape(-1, 2)


def obstacle_tracks(scenario: Scenario, t_end: float, points: int = TRACK_POINTS) -> list[np.ndarray]:
    """(points, 2) track of each moving obstacle's reference point over [0, t_end], in the order
    of :func:`reference_points`."""
    at = np.array([reference_points(scenario, t) for t in np.linspace(0.0, t_end, points)])
    return [at[:, j] for j in range(at.shape[1])]


def draw_tracks(ax: Axes, scenario: Scenario, t_end: float) -> None:
    """Each moving obstacle's track over [0, t_end] (its reference point) and its outline at t_end."""
    if not scenario.moving or t_end <= 0:
        return
    ell, rod = moving_indices(scenario)
    poses = track_poses(scenario, t_end)
    for j, i in enumerate(ell):
        track = np.array([p.ell_center[i] for p in poses])
        ax.plot(
            *track.T, ":", color="purple", lw=1.0, zorder=3, label="moving obstacle track" if j == 0 else None
        )
        last = poses[-1]
        angle = math.degrees(math.atan2(last.ell_rotation[i, 1], last.ell_rotation[i, 0]))
        a, b = scenario.ellipse_axes[i]
        ax.add_patch(
            Ellipse(
                tuple(last.ell_center[i]),
                2 * a,
                2 * b,
                angle=angle,
                fill=False,
                ec="purple",
                ls="--",
                lw=0.8,
                zorder=3,
                label="moving obstacle at the end" if j == 0 else None,
            )
        )
    for j, k in enumerate(rod):
        mid = np.array([0.5 * (p.rod_start[k] + p.rod_end[k]) for p in poses])
        ax.plot(
            *mid.T, ":", color="purple", lw=1.0, zorder=3, label=None if ell or j else "moving obstacle track"
        )
        ax.plot(
            *np.array([poses[-1].rod_start[k], poses[-1].rod_end[k]]).T,
            "--",
            color="purple",
            lw=1.4,
            zorder=3,
        )


def _ellipse_distance(points: np.ndarray, center, rotation, axes) -> np.ndarray:
    """Distance from each point to the ellipse (0 inside), by its outline polygon."""
    s = np.linspace(0.0, 2 * math.pi, _OUTLINE, endpoint=False)
    c, n = rotation
    local = np.stack([axes[0] * np.cos(s), axes[1] * np.sin(s)], axis=1)
    outline = center + local @ np.array([[c, n], [-n, c]])
    d = np.min(np.linalg.norm(points[:, None, :] - outline[None, :, :], axis=2), axis=1)
    rel = points - center
    du = (rel[:, 0] * c + rel[:, 1] * n) / axes[0]
    dv = (-rel[:, 0] * n + rel[:, 1] * c) / axes[1]
    return np.where(du * du + dv * dv < 1.0, 0.0, d)


def _rod_distance(points: np.ndarray, start, end) -> np.ndarray:
    seg = end - start
    lam = np.clip(((points - start) @ seg) / (seg @ seg), 0.0, 1.0)
    return np.linalg.norm(points - (start + lam[:, None] * seg), axis=1)


def nearest_moving_distance(run: Run) -> np.ndarray:
    """(T,) at each sample the smallest clearance between a body's protective disc and a moving
    obstacle [m]: |p_m − obstacle| − r_m (negative: overlap)."""
    sc = run.scenario
    ell, rod = moving_indices(sc)
    radii = sc.radii
    out = np.full(run.t.shape[0], np.inf)
    for j, (t, x) in enumerate(zip(run.t, run.state, strict=True)):
        if not np.all(np.isfinite(x)):
            continue
        p = body_centres(np.ascontiguousarray(x[: sc.n + 3]), sc.lengths)
        pose = scenario_poses(sc, float(t))
        best = math.inf
        for i in ell:
            d = _ellipse_distance(p, pose.ell_center[i], pose.ell_rotation[i], sc.ellipse_axes[i]) - radii
            best = min(best, float(np.min(d)))
        for k in rod:
            best = min(best, float(np.min(_rod_distance(p, pose.rod_start[k], pose.rod_end[k]) - radii)))
        out[j] = best
    return out


def distance_figure(run: Run) -> Figure:
    """The distance from the robot's protective discs to the nearest moving obstacle over time."""
    fig = Figure(figsize=(7.5, 3.6), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(run.t, nearest_moving_distance(run), color="purple", lw=1.0, label="nearest moving obstacle")
    ax.axhline(0.0, color="tab:red", lw=0.8, label="contact of a protective disc")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("clearance [m]")
    ax.set_title("Distance from the protective discs to the nearest moving obstacle")
    ax.legend(loc="upper right")
    return fig
