"""Moving obstacles: each obstacle's pose and velocity as pure functions of time, and ∂L/∂t.

An obstacle moves rigidly with its reference point (an ellipse's centre, a rod's midpoint); an
ellipse may also turn, ψ(t) = ψ0 + ω_s t. The reference point follows one of (``motion.type``):

- ``linear`` with ``velocity`` v: r(t) = r0 + v t folded back into the box in which the obstacle's
  bounding box stays inside the workspace (elastic reflection at the walls, per axis); with
  ``segment`` L > 0 it runs back and forth between r0 and r0 + L v/|v| instead.
- ``circle`` with ``center`` c and ``omega`` ω: r(t) = c + R e(φ0 + ω t), R = |r0 − c|.
- ``path`` with ``waypoints`` w1..wk and ``speed`` s: along r0, w1, .., wk at speed s, then back to r0
  (``loop: true``) or back along the same polyline (``loop: false``).

The kernels take a :class:`MotionTable` (numeric, one row per obstacle: ellipses first, then rods).
With the obstacles' known velocities, ∂L/∂t = F ∂Φ/∂t (walls, S and U do not move):
∂EO/∂t = −∇_p EO · ȯ + ω_s du dv (1/(A+r)² − 1/(B+r)²) and ∂RO/∂t = −(p − c) · ȯ (the closest point
moves with the rod; λ is stationary), see docs/moving_obstacles.md.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from mm_mujoco.lbcs.kinematics import body_centres

STATIC, REFLECT, PINGPONG, LOOP, CIRCLE = 0, 1, 2, 3, 4
SPEC_SIZE = 6  # REFLECT: vx, vy, lo_x, lo_y, hi_x, hi_y; PINGPONG/LOOP: speed; CIRCLE: cx, cy, R, ω, φ0


class MotionTable(NamedTuple):
    """Every obstacle's motion as arrays (N = q ellipses + z rods, ellipses first).

    kind (N,) int; spec (N, SPEC_SIZE); verts (N, K, 2) polyline vertices (r0 first); count (N,)
    int vertices used; spin (N,) [rad/s]; ref0 (N, 2) the reference point at t = 0.
    """

    kind: np.ndarray
    spec: np.ndarray
    verts: np.ndarray
    count: np.ndarray  # type: ignore[assignment]  # a field, shadowing tuple.count (numba reads it by name)
    spin: np.ndarray
    ref0: np.ndarray


class ObstaclePoses(NamedTuple):
    """Obstacle geometry and velocities at one time (the kernels' arrays, same shapes)."""

    ell_center: np.ndarray  # (q, 2)
    ell_rotation: np.ndarray  # (q, 2) cos ψ, sin ψ
    ell_velocity: np.ndarray  # (q, 2)
    ell_spin: np.ndarray  # (q,)
    rod_start: np.ndarray  # (z, 2)
    rod_end: np.ndarray  # (z, 2)
    rod_velocity: np.ndarray  # (z, 2)


@njit(cache=True)
def _fold(s, lo, hi):
    """s reflected into [lo, hi] (a triangle wave), and the sign of its derivative."""
    width = hi - lo
    if width <= 0.0:
        return lo, 0.0
    u = (s - lo) % (2.0 * width)
    if u <= width:
        return lo + u, 1.0
    return lo + 2.0 * width - u, -1.0


@njit(cache=True)
def _polyline(s, verts, count, closed):
    """The point at arc length s along verts[0..count) (closed: and back to verts[0]; else back and
    forth), and the unit tangent with its sign."""
    edges = count if closed else count - 1
    total = 0.0
    for j in range(edges):
        a = verts[j]
        b = verts[(j + 1) % count]
        total += math.hypot(b[0] - a[0], b[1] - a[1])
    if total <= 0.0:
        return verts[0, 0], verts[0, 1], 0.0, 0.0
    sign = 1.0
    if closed:
        s = s % total
    else:
        s = s % (2.0 * total)
        if s > total:
            s = 2.0 * total - s
            sign = -1.0
    for j in range(edges):
        a = verts[j]
        b = verts[(j + 1) % count]
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        if s <= length or j == edges - 1:
            if length <= 0.0:
                continue
            ux = (b[0] - a[0]) / length
            uy = (b[1] - a[1]) / length
            s = min(s, length)
            return a[0] + s * ux, a[1] + s * uy, sign * ux, sign * uy
        s -= length
    return verts[0, 0], verts[0, 1], 0.0, 0.0


@njit(cache=True)
def reference_point(t, kind, spec, verts, count, ref0):
    """(x, y, vx, vy) of one obstacle's reference point at time t (module doc)."""
    if kind == REFLECT:
        x, sx = _fold(ref0[0] + spec[0] * t, spec[2], spec[4])
        y, sy = _fold(ref0[1] + spec[1] * t, spec[3], spec[5])
        return x, y, sx * spec[0], sy * spec[1]
    if kind == PINGPONG or kind == LOOP:
        speed = spec[0]
        x, y, ux, uy = _polyline(speed * t, verts, count, kind == LOOP)
        return x, y, speed * ux, speed * uy
    if kind == CIRCLE:
        phase = spec[4] + spec[3] * t
        c = math.cos(phase)
        s = math.sin(phase)
        radius = spec[2]
        return spec[0] + radius * c, spec[1] + radius * s, -radius * spec[3] * s, radius * spec[3] * c
    return ref0[0], ref0[1], 0.0, 0.0


@njit(cache=True)
def pose_buffers(q, z):
    """Writable arrays of :class:`ObstaclePoses`' shapes (q ellipses, z rods), for :func:`poses_into`."""
    return (
        np.zeros((q, 2)),
        np.zeros((q, 2)),
        np.zeros((q, 2)),
        np.zeros(q),
        np.zeros((z, 2)),
        np.zeros((z, 2)),
        np.zeros((z, 2)),
    )


@njit(cache=True)
def _poses_kernel(t, kind, spec, verts, count, spin, ref0, ell_center0, ell_angle0, rod_start0, rod_end0):
    out = pose_buffers(ell_center0.shape[0], rod_start0.shape[0])
    rows = np.arange(kind.shape[0])
    poses_into(
        t, rows, kind, spec, verts, count, spin, ref0, ell_center0, ell_angle0, rod_start0, rod_end0, *out
    )
    return out


def moving_rows(table: MotionTable) -> np.ndarray:
    """The rows of ``table`` whose pose changes with time (a translation or a spin): the others'
    are the same at every time, bit for bit (their offset from t = 0 is 0.0, their angle ψ0 + 0·t)."""
    return np.flatnonzero((table.kind != STATIC) | (table.spin != 0.0)).astype(np.int64)


@njit(cache=True)
def poses_into(
    t,
    rows,
    kind,
    spec,
    verts,
    count,
    spin,
    ref0,
    ell_center0,
    ell_angle0,
    rod_start0,
    rod_end0,
    ell_center,
    ell_rotation,
    ell_velocity,
    ell_spin,
    rod_start,
    rod_end,
    rod_velocity,
):
    """The obstacles of ``rows`` (indices into the table) at time t written into the seven
    :class:`ObstaclePoses` arrays (no allocation: the right-hand side poses them at every time
    the solver asks; the rows left out keep what they hold)."""
    q = ell_center0.shape[0]
    for i in rows:
        x, y, vx, vy = reference_point(t, kind[i], spec[i], verts[i], count[i], ref0[i])
        dx = x - ref0[i, 0]
        dy = y - ref0[i, 1]
        if i < q:
            ell_center[i, 0] = ell_center0[i, 0] + dx
            ell_center[i, 1] = ell_center0[i, 1] + dy
            angle = ell_angle0[i] + spin[i] * t
            ell_rotation[i, 0] = math.cos(angle)
            ell_rotation[i, 1] = math.sin(angle)
            ell_velocity[i, 0] = vx
            ell_velocity[i, 1] = vy
            ell_spin[i] = spin[i]
        else:
            k = i - q
            rod_start[k, 0] = rod_start0[k, 0] + dx
            rod_start[k, 1] = rod_start0[k, 1] + dy
            rod_end[k, 0] = rod_end0[k, 0] + dx
            rod_end[k, 1] = rod_end0[k, 1] + dy
            rod_velocity[k, 0] = vx
            rod_velocity[k, 1] = vy


@njit(cache=True)
def _dldt_kernel(
    state,
    lengths,
    radii,
    target,
    ell_center,
    ell_axes,
    ell_rotation,
    gamma,
    ell_velocity,
    ell_spin,
    rod_start,
    rod_end,
    sigma,
    rod_velocity,
):
    """∂L/∂t = F Σ_m (Σ_l −γ_ml/EO² ∂EO/∂t + Σ_k −σ_mk/RO² ∂RO/∂t) at fixed state (module doc)."""
    n3 = lengths.shape[0] + 2
    q = state[:n3]
    p = body_centres(q, lengths)
    total = 0.0
    for m in range(p.shape[0]):
        px = p[m, 0]
        py = p[m, 1]
        r = radii[m]
        for l in range(ell_center.shape[0]):
            c = ell_rotation[l, 0]
            s = ell_rotation[l, 1]
            dx = px - ell_center[l, 0]
            dy = py - ell_center[l, 1]
            du = dx * c + dy * s
            dv = -dx * s + dy * c
            ia = 1.0 / ((ell_axes[l, 0] + r) * (ell_axes[l, 0] + r))
            ib = 1.0 / ((ell_axes[l, 1] + r) * (ell_axes[l, 1] + r))
            eo = 0.5 * (du * du * ia + dv * dv * ib - 1.0)
            gx = du * ia * c - dv * ib * s
            gy = du * ia * s + dv * ib * c
            deo = -(gx * ell_velocity[l, 0] + gy * ell_velocity[l, 1]) + ell_spin[l] * du * dv * (ia - ib)
            total += -gamma[m, l] / (eo * eo) * deo
        for k in range(rod_start.shape[0]):
            sx = rod_end[k, 0] - rod_start[k, 0]
            sy = rod_end[k, 1] - rod_start[k, 1]
            lam = ((px - rod_start[k, 0]) * sx + (py - rod_start[k, 1]) * sy) / (sx * sx + sy * sy)
            lam = min(1.0, max(0.0, lam))
            ex = px - (rod_start[k, 0] + lam * sx)
            ey = py - (rod_start[k, 1] + lam * sy)
            ro = 0.5 * (ex * ex + ey * ey - r * r)
            dro = -(ex * rod_velocity[k, 0] + ey * rod_velocity[k, 1])
            total += -sigma[m, k] / (ro * ro) * dro
    ex = q[0] - target[0]
    ey = q[1] - target[1]
    return 0.5 * (ex * ex + ey * ey) * total


@njit(cache=True)
def obstacle_minima_kernel(
    times,
    states,
    kind,
    spec,
    verts,
    count,
    spin,
    ref0,
    ell_center0,
    ell_angle0,
    rod_start0,
    rod_end0,
    rows,
    ell_center,
    ell_rotation,
    ell_velocity,
    ell_spin,
    rod_start,
    rod_end,
    rod_velocity,
    lengths,
    radii,
    ell_axes,
):
    """(min EO, min RO) over every body, obstacle and time: states[:, j] at times[j], the obstacles
    where they are then (+inf for an empty family). The moving barriers of one solver step.

    The seven pose arrays are scratch (:func:`pose_buffers`) holding every obstacle's pose but for
    ``rows``, which are posed at each time (:func:`poses_into`)."""
    min_eo = np.inf
    min_ro = np.inf
    n3 = lengths.shape[0] + 2
    for j in range(times.shape[0]):
        poses_into(
            times[j],
            rows,
            kind,
            spec,
            verts,
            count,
            spin,
            ref0,
            ell_center0,
            ell_angle0,
            rod_start0,
            rod_end0,
            ell_center,
            ell_rotation,
            ell_velocity,
            ell_spin,
            rod_start,
            rod_end,
            rod_velocity,
        )
        p = body_centres(states[:n3, j].copy(), lengths)
        for m in range(p.shape[0]):
            r = radii[m]
            for l in range(ell_center.shape[0]):
                c = ell_rotation[l, 0]
                s = ell_rotation[l, 1]
                dx = p[m, 0] - ell_center[l, 0]
                dy = p[m, 1] - ell_center[l, 1]
                du = (dx * c + dy * s) / (ell_axes[l, 0] + r)
                dv = (-dx * s + dy * c) / (ell_axes[l, 1] + r)
                min_eo = min(min_eo, 0.5 * (du * du + dv * dv - 1.0))
            for k in range(rod_start.shape[0]):
                sx = rod_end[k, 0] - rod_start[k, 0]
                sy = rod_end[k, 1] - rod_start[k, 1]
                lam = ((p[m, 0] - rod_start[k, 0]) * sx + (p[m, 1] - rod_start[k, 1]) * sy) / (
                    sx * sx + sy * sy
                )
                lam = min(1.0, max(0.0, lam))
                ex = p[m, 0] - (rod_start[k, 0] + lam * sx)
                ey = p[m, 1] - (rod_start[k, 1] + lam * sy)
                min_ro = min(min_ro, 0.5 * (ex * ex + ey * ey - r * r))
    return min_eo, min_ro


# ---------------------------------------------------------------- Python side
def poses(table: MotionTable, geometry: tuple, t: float) -> ObstaclePoses:
    """The obstacles at time t; ``geometry`` = (ellipse centres (q, 2), angles (q,), rod starts
    (z, 2), rod ends (z, 2)) at t = 0."""
    return ObstaclePoses(*_poses_kernel(float(t), *table, *geometry))


def dldt(params, pose: ObstaclePoses, state: np.ndarray) -> float:
    """∂L/∂t at a state for obstacles posed (and moving) as ``pose``; ``params`` a ControlParams
    (its target, gains, radii; its obstacle arrays are not read)."""
    return float(
        _dldt_kernel(
            np.asarray(state, dtype=float),
            params.lengths,
            params.radii,
            params.target,
            pose.ell_center,
            params.ell_axes,
            pose.ell_rotation,
            params.gamma,
            pose.ell_velocity,
            pose.ell_spin,
            pose.rod_start,
            pose.rod_end,
            params.sigma,
            pose.rod_velocity,
        )
    )


OBSTACLE_FIELDS = ("ell_center", "ell_rotation", "rod_start", "rod_end")


def posed_params(params, pose: ObstaclePoses):
    """``params`` (ControlParams) with the obstacles where ``pose`` has them."""
    return params._replace(**{name: getattr(pose, name) for name in OBSTACLE_FIELDS})


def obstacle_slots(args: tuple, params) -> tuple[int, ...]:
    """Where a model's kernel arguments hold ``params``' obstacle arrays (passed through by identity),
    in :data:`OBSTACLE_FIELDS` order, so :func:`posed_args` can replace them at each time."""
    slots = []
    for name in OBSTACLE_FIELDS:
        array = getattr(params, name)
        found = [i for i, a in enumerate(args) if a is array]
        if len(found) != 1:
            raise ValueError(f"kernel arguments do not pass {name} through")
        slots.append(found[0])
    return tuple(slots)


def posed_args(args: tuple, slots: tuple[int, ...], pose: ObstaclePoses) -> tuple:
    """Kernel arguments with the obstacle arrays replaced by ``pose``'s."""
    out = list(args)
    for slot, name in zip(slots, OBSTACLE_FIELDS, strict=True):
        out[slot] = getattr(pose, name)
    return tuple(out)


def _half_extents(kind: str, shape: np.ndarray, angle: float, spin: float) -> np.ndarray:
    """Half the bounding box of an obstacle about its reference point: an ellipse (shape = axes;
    a turning one any way round), a rod (shape = end − start)."""
    if kind == "rod":
        return np.abs(shape) / 2.0
    if spin != 0.0:
        return np.full(2, float(np.max(shape)))
    c, s = math.cos(angle), math.sin(angle)
    return np.array([math.hypot(shape[0] * c, shape[1] * s), math.hypot(shape[0] * s, shape[1] * c)])


def _row(motion, ref0: np.ndarray, half: np.ndarray, workspace: np.ndarray) -> tuple[int, np.ndarray, list]:
    """(kind, spec, polyline vertices) of one motion (see the module doc)."""
    spec = np.zeros(SPEC_SIZE)
    if motion is None or motion.type is None:
        return STATIC, spec, [ref0]
    if motion.type == "linear":
        velocity = np.asarray(motion.velocity, dtype=float)
        speed = float(np.hypot(*velocity))
        if motion.segment > 0.0 and speed > 0.0:
            spec[0] = speed
            return PINGPONG, spec, [ref0, ref0 + motion.segment * velocity / speed]
        # the box where the bounding box stays inside; an obstacle already past a wall turns there
        lo = np.minimum(half, ref0)
        hi = np.maximum(workspace - half, ref0)
        spec[:6] = [*velocity, *lo, *hi]
        return REFLECT, spec, [ref0]
    if motion.type == "circle":
        center = np.asarray(motion.center, dtype=float)
        spec[:5] = [*center, math.dist(ref0, center), motion.omega, math.atan2(*(ref0 - center)[::-1])]
        return CIRCLE, spec, [ref0]
    spec[0] = motion.speed
    return (LOOP if motion.loop else PINGPONG), spec, [ref0, *np.asarray(motion.waypoints, dtype=float)]


def motion_table(scenario) -> MotionTable:
    """The :class:`MotionTable` of a scenario's ``ellipse_motion`` and ``rod_motion``."""
    q = scenario.ellipse_center.shape[0]
    z = scenario.rod_start.shape[0]
    ell = tuple(scenario.ellipse_motion) or (None,) * q
    rod = tuple(scenario.rod_motion) or (None,) * z
    rows, spins, refs = [], [], []
    for i in range(q):
        ref0 = np.array(scenario.ellipse_center[i], dtype=float)
        spin = 0.0 if ell[i] is None else float(ell[i].spin)
        half = _half_extents("ellipse", scenario.ellipse_axes[i], float(scenario.ellipse_angle[i]), spin)
        rows.append(_row(ell[i], ref0, half, scenario.workspace))
        spins.append(spin)
        refs.append(ref0)
    for k in range(z):
        start, end = scenario.rod_start[k], scenario.rod_end[k]
        ref0 = 0.5 * (np.asarray(start) + np.asarray(end))
        rows.append(_row(rod[k], ref0, _half_extents("rod", end - start, 0.0, 0.0), scenario.workspace))
        spins.append(0.0)
        refs.append(ref0)
    most = max((len(r[2]) for r in rows), default=1)
    verts = np.zeros((len(rows), most, 2))
    for i, row in enumerate(rows):
        verts[i, : len(row[2])] = row[2]
    return MotionTable(
        kind=np.array([r[0] for r in rows], dtype=np.int64),
        spec=np.array([r[1] for r in rows]).reshape(-1, SPEC_SIZE),
        verts=verts,
        count=np.array([len(r[2]) for r in rows], dtype=np.int64),
        spin=np.array(spins, dtype=float),
        ref0=np.array(refs, dtype=float).reshape(-1, 2),
    )


def peak_speed(scenario) -> float:
    """The fastest any obstacle's reference point moves [m/s] (0 for a fixed layout)."""
    if not scenario.moving:
        return 0.0
    table = scenario.motion
    speeds = [0.0]
    motions = [*(scenario.ellipse_motion or ()), *(scenario.rod_motion or ())]
    for i, motion in enumerate(motions):
        if motion is not None:
            speeds.append(motion.peak_speed(table.ref0[i]))
    return max(speeds)


def scenario_poses(scenario, t: float) -> ObstaclePoses:
    """A scenario's obstacles at time t."""
    return poses(scenario.motion, scenario.obstacle_geometry, t)
