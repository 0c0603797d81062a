"""Pure metrics between sampled trajectories: time-aligned errors and timing-free path distances.

Everything here takes plain arrays (times [s], planar points [m]) and knows nothing of runs,
backends or scenarios; :mod:`mm_mujoco.fidelity.compare` applies it to an ODE run and a MuJoCo run.

Definitions (copied into the README):

- **Time-aligned error** e(t) = |a(t) − b(t)| on a common uniform grid over the overlap
  [0, min(T_a, T_b)] of the two runs, both linearly interpolated onto it; RMS = √(mean e²) over the
  grid, max, and the value at the end of the overlap. Samples after the shorter run ended are not
  used (the final-position difference compares the two end states whatever their times).
- **Discrete Fréchet distance** (Eiter & Mannila 1994): the smallest leash length over all monotone
  couplings of the two point sequences, both walked from start to end; it depends on the order of
  the points but not on their timing.
- **Hausdorff distance**: max(sup_a min_b |a − b|, sup_b min_a |a − b|) between the two point sets;
  neither order nor timing matters.
- Both path distances are taken on paths **resampled by arc length** with one common spacing
  s = max(length_a, length_b)/(max_points − 1) (at most ``max_points`` points each, default 5000),
  so that the O(N·M) Fréchet recursion stays bounded for 10⁴-sample runs and uneven sampling
  (a robot at rest) does not weigh in. The discretisation adds at most s to the continuous Fréchet
  distance (and the chords cut corners by less than s); s is reported with the result.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

DEFAULT_MAX_POINTS = 5000


class AlignedError(NamedTuple):
    """Time-aligned error over the overlap of two runs (see module doc)."""

    t: np.ndarray  # (G,) common grid [s]
    error: np.ndarray  # (G,) |a(t) − b(t)| [m]
    rms: float
    max: float
    end: float
    t_overlap: float


class PathDistances(NamedTuple):
    """Timing-free distances between two planar paths [m] and the resampling spacing used."""

    frechet: float
    hausdorff: float
    spacing: float


def time_weights(t: np.ndarray) -> np.ndarray:
    """Trapezoid weights of samples at times ``t`` (T,), normalised to sum to 1.

    Time averages and fractions use them, so an off-grid final sample weighs what it spans.
    """
    t = np.asarray(t, dtype=float)
    if t.size < 2 or t[-1] <= t[0]:
        return np.full(t.size, 1.0 / max(t.size, 1))
    w = np.empty_like(t)
    w[0] = 0.5 * (t[1] - t[0])
    w[-1] = 0.5 * (t[-1] - t[-2])
    w[1:-1] = 0.5 * (t[2:] - t[:-2])
    return w / w.sum()


def time_fraction(t: np.ndarray, mask: np.ndarray) -> float:
    """Fraction of the run's time [0, 1] during which ``mask`` (T,) holds."""
    if np.size(t) == 0:
        return 0.0
    return float(np.sum(time_weights(t) * np.asarray(mask, dtype=bool)))


def time_rms(t: np.ndarray, values: np.ndarray) -> float:
    """Root mean square of ``values`` (T,) over time, √(∫x² dt / ∫dt)."""
    if np.size(t) == 0:
        return 0.0
    return float(math.sqrt(np.sum(time_weights(t) * np.square(values))))


def interpolate(t: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` (T, d) sampled at ``t`` onto ``grid`` (G,) → (G, d)."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        return np.interp(grid, t, values)
    return np.stack([np.interp(grid, t, values[:, j]) for j in range(values.shape[1])], axis=1)


def common_grid(t_a: np.ndarray, t_b: np.ndarray) -> np.ndarray:
    """Uniform grid over the overlap [0, min(T_a, T_b)] at the finer median sampling step.

    The overlap end is always the last grid point.
    """
    end = min(float(t_a[-1]), float(t_b[-1]))
    steps = [np.median(np.diff(t)) for t in (t_a, t_b) if np.size(t) > 1]
    dt = min(steps) if steps else end
    start = max(float(t_a[0]), float(t_b[0]))
    if end <= start or dt <= 0:
        return np.array([start])
    count = int(math.floor((end - start) / dt + 1e-9))
    grid = start + dt * np.arange(count + 1)
    return grid if grid[-1] >= end - 1e-12 else np.append(grid, end)


def aligned_error(t_a: np.ndarray, a: np.ndarray, t_b: np.ndarray, b: np.ndarray) -> AlignedError:
    """Time-aligned error between point tracks a (T_a, d) and b (T_b, d) (see module doc)."""
    grid = common_grid(t_a, t_b)
    err = np.linalg.norm(interpolate(t_a, a, grid) - interpolate(t_b, b, grid), axis=1)
    return AlignedError(
        t=grid, error=err, rms=time_rms(grid, err), max=float(err.max()), end=float(err[-1]),
        t_overlap=float(grid[-1] - grid[0]),
    )  # fmt: skip


def arc_length(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length (N,) along a polyline of points (N, 2), 0 at the first point [m]."""
    seg = np.linalg.norm(np.diff(np.asarray(points, dtype=float), axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def resample_by_arc_length(
    points: np.ndarray, spacing: float, values: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Points at equal arc-length steps ≤ ``spacing`` along the polyline (N, 2), both ends kept.

    ``values`` (N, ...) sampled with the points (e.g. their times) are carried along by linear
    interpolation in arc length. A path of zero length resamples to its first point.
    """
    points = np.asarray(points, dtype=float)
    s = arc_length(points)
    # zero-length segments (a robot at rest) would make arc length non-increasing
    keep = np.concatenate([[True], np.diff(s) > 0])
    s, pts = s[keep], points[keep]
    vals = None if values is None else np.asarray(values, dtype=float)[keep]
    if s[-1] <= 0 or spacing <= 0:
        return pts[:1].copy(), None if vals is None else vals[:1].copy()
    count = int(math.ceil(s[-1] / spacing - 1e-9)) + 1
    s_new = np.linspace(0.0, s[-1], max(count, 2))
    out = interpolate(s, pts, s_new)
    return out, None if vals is None else interpolate(s, vals, s_new)


@njit(cache=True)
def discrete_frechet(p: np.ndarray, q: np.ndarray) -> float:
    """Discrete Fréchet distance between point sequences p (N, d) and q (M, d) [m].

    The coupling recursion c(i, j) = max(|p_i − q_j|, min(c(i−1, j), c(i−1, j−1), c(i, j−1))),
    c(0, 0) = |p_0 − q_0|, evaluated row by row in O(N·M) time and O(M) memory.
    """
    n, m = p.shape[0], q.shape[0]
    prev = np.empty(m)
    cur = np.empty(m)
    for i in range(n):
        for j in range(m):
            d = 0.0
            for k in range(p.shape[1]):
                diff = p[i, k] - q[j, k]
                d += diff * diff
            d = math.sqrt(d)
            if i == 0 and j == 0:
                best = 0.0
            elif i == 0:
                best = cur[j - 1]
            elif j == 0:
                best = prev[0]
            else:
                best = min(prev[j], prev[j - 1], cur[j - 1])
            cur[j] = max(d, best)
        prev, cur = cur, prev
    return prev[m - 1]


def hausdorff(p: np.ndarray, q: np.ndarray) -> float:
    """Hausdorff distance between point sets p (N, d) and q (M, d) [m] (k-d tree queries)."""
    forward = cKDTree(q).query(p)[0].max()
    backward = cKDTree(p).query(q)[0].max()
    return float(max(forward, backward))


def path_distances(a: np.ndarray, b: np.ndarray, max_points: int = DEFAULT_MAX_POINTS) -> PathDistances:
    """Discrete Fréchet and Hausdorff distances between planar paths a and b after resampling
    both by arc length with one spacing (at most ``max_points`` points each; module doc)."""
    length = max(arc_length(a)[-1], arc_length(b)[-1])
    spacing = length / (max(max_points, 2) - 1)
    ra, _ = resample_by_arc_length(a, spacing)
    rb, _ = resample_by_arc_length(b, spacing)
    return PathDistances(
        frechet=float(discrete_frechet(ra, rb)), hausdorff=hausdorff(ra, rb), spacing=float(spacing)
    )


def lag_along_path(
    t_ref: np.ndarray,
    ref: np.ndarray,
    t_other: np.ndarray,
    other: np.ndarray,
    min_speed: float = 0.01,
) -> tuple[np.ndarray, np.ndarray]:
    """Split the deviation of ``other`` from the reference path into off-path distance and lag.

    For each sample b(t) of ``other`` (T, 2): off-path distance d(t) = the distance from b(t) to the
    reference polyline (its samples joined by segments), and lag(t) = t − τ, where τ is the
    reference's time at the nearest point (linear along the segment) [s]; lag > 0 means ``other``
    is behind. The lag is NaN where ``other`` moves slower than ``min_speed`` [m/s] (at rest it
    has no position along the path to be late for). An aligned error much larger than d(t) is a
    time lag along the same path, not a different path.
    """
    t_other = np.asarray(t_other, dtype=float)
    other = np.asarray(other, dtype=float)
    dist, tau = project_on_polyline(np.asarray(ref, dtype=float), np.asarray(t_ref, float), other)
    lag = t_other - tau
    lag[_speed(t_other, other) < min_speed] = np.nan
    return dist, lag


def project_on_polyline(
    path: np.ndarray, values: np.ndarray, query: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each query point (Q, 2) to the polyline ``path`` (N, 2), and ``values`` (N,)
    interpolated at the nearest point.

    The nearest point is sought on the (up to two) segments next to the nearest vertex: exact where
    the segments are short against the path's radius of curvature, as for sampled trajectories.
    """
    keep = np.concatenate([[True], np.any(np.diff(path, axis=0) != 0, axis=1)])
    path, values = path[keep], values[keep]
    _, nearest = cKDTree(path).query(query)
    if path.shape[0] == 1:
        return np.linalg.norm(query - path[0], axis=1), np.full(query.shape[0], values[0])
    best = np.full(query.shape[0], np.inf)
    value = np.empty(query.shape[0])
    for start in (nearest - 1, nearest):
        start = np.clip(start, 0, path.shape[0] - 2)
        a, b = path[start], path[start + 1]
        ab = b - a
        lam = np.clip(np.einsum("ij,ij->i", query - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
        d = np.linalg.norm(query - (a + lam[:, None] * ab), axis=1)
        better = d < best
        best[better] = d[better]
        value[better] = (values[start] + lam * (values[start + 1] - values[start]))[better]
    return best, value


def _speed(t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(T,) speed along a sampled track by central differences (one-sided at the ends)."""
    if t.size < 2:
        return np.zeros(t.size)
    velocity = np.gradient(points, t, axis=0)
    return np.linalg.norm(velocity, axis=1)


def steering_beyond(
    v0: np.ndarray, omega0: np.ndarray, length: float, phi_max: float, omega_tol: float = 1e-3
) -> np.ndarray:
    """(T,) bool: the yaw rate ω0 at speed v0 needs a steering angle beyond φ_max.

    A rear-wheel-driven car of wheelbase ℓ0 turns with ω0 = v0 tan φ / ℓ0, so ω0 needs
    |atan(ℓ0 ω0 / v0)| > φ_max ⇔ |ℓ0 ω0| > tan φ_max · |v0|, which also counts turning while v0 ≈ 0
    (the paper's on-the-spot turn) as beyond. Samples with |ω0| ≤ ``omega_tol`` [rad/s] (at rest,
    driving straight) never count.
    """
    omega0 = np.asarray(omega0, dtype=float)
    needed = np.abs(length * omega0) > math.tan(phi_max) * np.abs(np.asarray(v0, dtype=float))
    return needed & (np.abs(omega0) > omega_tol)


def first_entry_time(t: np.ndarray, points: np.ndarray, centre: np.ndarray, radius: float) -> float | None:
    """First sample time at which ``points`` (T, 2) lie within ``radius`` of ``centre``, or None."""
    inside = np.hypot(*(np.asarray(points) - np.asarray(centre)).T) <= radius
    hits = np.flatnonzero(inside)
    return float(t[hits[0]]) if hits.size else None


def intervals(mask: np.ndarray | Sequence[bool]) -> list[tuple[int, int]]:
    """Index ranges [start, stop) of the maximal runs where ``mask`` (T,) holds."""
    mask = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]
