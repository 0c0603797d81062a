"""A clearance-aware route for the end-effector: the global half of guided LbCS.

A pure function of the scenario (:func:`plan_route`): the workspace is rasterised on a square
grid; clearance is the distance of every cell centre to the nearest ellipse, rod or wall
(``scipy.ndimage.distance_transform_edt``); an 8-connected Dijkstra (``scipy.sparse.csgraph``)
finds the cheapest cell path, each step costing its length times the mean cell cost of its two
ends. The cost rises as clearance shrinks; cells inside the inflation (clearance below r0 +
margin, r0 the platform's protective radius) are very expensive rather than forbidden, so a start
or target inside an inflation still gets a route; only cells inside an obstacle are forbidden.
Waypoints are taken every ``spacing`` of arc length along the path, the last one the target:
each leg then is a plain LbCS problem (paper Theorem 1 with p = the waypoint).

The grid's cells and the route's waypoints are counted before either is allocated
(:func:`grid_cells`, :func:`waypoint_count`): past :data:`MAX_CELLS` or :data:`MAX_WAYPOINTS`
the input is refused with a ConfigError naming ``guidance.grid`` or ``guidance.spacing``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from mm_mujoco.errors import ConfigError
from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.scenario import GuidanceSettings, Scenario

# Cost of a cell: 1 + CLEAR_WEIGHT (R/d)² outside the inflation radius R (so a route keeps
# clear of obstacles when the detour is short), INFLATION_COST and more inside it.
CLEAR_WEIGHT = 4.0
INFLATION_COST = 1000.0
_STEPS = ((0, 1), (1, 0), (1, 1), (1, -1))  # half of the 8 neighbours; edges are symmetric
# Cells of the planning grid. The bundled configs plan 200 x 200 = 40 000 (0.25 m on 50 m); a cell
# costs ~450 B at the peak and ~6 µs, so 1e6 cells (0.05 m on 50 m) plan in ~6 s and ~0.45 GB.
MAX_CELLS = 1_000_000
# Waypoints of a route. The bundled routes have ~25 (one every 3 m); each is a leg of the run, and
# a waypoint closer than a grid cell to the next adds legs but no guidance.
MAX_WAYPOINTS = 10_000


class NoRouteError(ConfigError):
    """The start and the target are not connected through free space."""


@dataclass(frozen=True)
class Route:
    """A planned route: the cell path (P, 2) with exact end points, its waypoints (K, 2; the
    last one the target), the path length [m] and the planning wall time [s]."""

    path: np.ndarray
    waypoints: np.ndarray
    length: float
    planning_time_s: float


@dataclass(frozen=True)
class Clearance:
    """Clearance [m] per cell ((ny, nx), cell (i, j) centred at ((j+½)h, (i+½)h)) and the cells
    inside an obstacle."""

    distance: np.ndarray
    blocked: np.ndarray
    cell: float


def grid_cells(workspace: np.ndarray, cell: float) -> tuple[int, int]:
    """(nx, ny) cells of side ``cell`` covering the workspace; a ConfigError naming
    ``guidance.grid`` past :data:`MAX_CELLS` (checked in floats, before anything is allocated)."""
    fx, fy = max(1.0, float(workspace[0]) / cell), max(1.0, float(workspace[1]) / cell)
    if not fx * fy <= MAX_CELLS:  # an upper bound of the count, and false for inf
        raise ConfigError(
            f"guidance.grid: {cell:g} m on the {workspace[0]:g} × {workspace[1]:g} m workspace is "
            f"{fx * fy:.3g} cells; the route planner takes at most {MAX_CELLS} (a coarser grid)"
        )
    return max(1, int(math.floor(fx))), max(1, int(math.floor(fy)))


def waypoint_count(length: float, spacing: float, along: str = "the planned route") -> float:
    """About how many waypoints ``length`` [m] of route gets (one every ``spacing``); a
    ConfigError naming ``guidance.spacing`` past :data:`MAX_WAYPOINTS`."""
    count = length / spacing
    if not count <= MAX_WAYPOINTS:
        raise ConfigError(
            f"guidance.spacing: {spacing:g} m along {along} ({length:.4g} m) is {count:.3g} waypoints; "
            f"a route has at most {MAX_WAYPOINTS} (a larger spacing)"
        )
    return count


def check_size(scenario: Scenario, settings: GuidanceSettings) -> None:
    """Refuse a route whose grid or waypoints would pass the bounds, before planning: the grid's
    cells, and the waypoints of the straight line from start to target (no route is shorter)."""
    grid_cells(scenario.workspace, settings.grid)
    shortest = math.dist(scenario.initial_state[:2], scenario.target_center)
    waypoint_count(shortest, settings.spacing, "the straight line from initial.ee to target.center")


def cell_centres(workspace: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """x (nx,) and y (ny,) of the cell centres covering the workspace [0, η1] × [0, η2]."""
    nx, ny = grid_cells(workspace, cell)
    return (np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell


def _fixed(motions: tuple, count: int) -> list[bool]:
    """Which of ``count`` obstacles stand still (``motions``: one per obstacle, or empty)."""
    return [True] * count if not motions else [m is None for m in motions]


def obstacle_mask(scenario: Scenario, cell: float) -> np.ndarray:
    """Cells (ny, nx) whose centre lies inside an ellipse or within half a cell diagonal of a rod
    (so every rod is a 4-connected chain of cells that an 8-connected path cannot slip through).
    Only the fixed obstacles: moving ones are left to the controller (docs/moving_obstacles.md)."""
    xs, ys = cell_centres(scenario.workspace, cell)
    px, py = np.meshgrid(xs, ys)
    mask = np.zeros(px.shape, dtype=bool)
    ell_fixed = _fixed(scenario.ellipse_motion, scenario.ellipse_center.shape[0])
    rod_fixed = _fixed(scenario.rod_motion, scenario.rod_start.shape[0])
    for c, (a, b), psi, fixed in zip(
        scenario.ellipse_center, scenario.ellipse_axes, scenario.ellipse_angle, ell_fixed, strict=True
    ):
        if not fixed:
            continue
        dx, dy = px - c[0], py - c[1]
        du = dx * math.cos(psi) + dy * math.sin(psi)
        dv = -dx * math.sin(psi) + dy * math.cos(psi)
        mask |= (du / a) ** 2 + (dv / b) ** 2 <= 1.0
    for s, e, fixed in zip(scenario.rod_start, scenario.rod_end, rod_fixed, strict=True):
        if fixed:
            mask |= _segment_distance(px, py, s, e) <= cell / math.sqrt(2.0)
    return mask


def _segment_distance(px: np.ndarray, py: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Distance of points to the segment start–end (λ clipped to [0, 1], as the RO functions)."""
    d = end - start
    lam = np.clip(((px - start[0]) * d[0] + (py - start[1]) * d[1]) / float(d @ d), 0.0, 1.0)
    return np.hypot(px - start[0] - lam * d[0], py - start[1] - lam * d[1])


def clearance(scenario: Scenario, cell: float) -> Clearance:
    """Distance of each cell centre to the nearest obstacle cell or wall [m]."""
    blocked = obstacle_mask(scenario, cell)
    xs, ys = cell_centres(scenario.workspace, cell)
    to_walls = np.minimum.outer(
        np.minimum(ys, scenario.workspace[1] - ys), np.minimum(xs, scenario.workspace[0] - xs)
    )
    if blocked.any():
        to_obstacles = ndimage.distance_transform_edt(~blocked) * cell
    else:
        to_obstacles = np.full(blocked.shape, np.inf)
    return Clearance(np.minimum(to_walls, to_obstacles), blocked, cell)


def min_clearance_along(clear: Clearance, polyline: np.ndarray) -> float:
    """The least clearance [m] of the cells a polyline (P, 2) passes (sampled every half cell).

    Called at every solver step of a guided run (hand-over look-ahead): the sampling is compiled
    (:func:`_min_clearance_kernel`); the sample counts use ``math.dist`` as the plain-numpy
    version did, so the same cells are read."""
    polyline = np.asarray(polyline, dtype=float)
    counts = np.array(
        [
            sample_count(a, b, clear.cell)
            for a, b in zip(polyline[:-1].tolist(), polyline[1:].tolist(), strict=True)
        ],
        dtype=np.int64,
    )
    return float(_min_clearance_kernel(clear.distance, clear.cell, polyline, counts))


def min_clearances_along(clear: Clearance, polylines: Sequence[Sequence[Sequence[float]]]) -> list[float]:
    """:func:`min_clearance_along` of each polyline (given as lists of (x, y) floats), in one
    compiled call: the look-ahead asks for three at every solver step of a guided run."""
    points: list[Sequence[float]] = []
    counts: list[int] = []  # aligned with the points: the samples of the segment each begins
    ends: list[int] = []
    for polyline in polylines:
        a = polyline[0]
        for b in polyline[1:]:
            counts.append(sample_count(a, b, clear.cell))
            a = b
        counts.append(0)
        points += polyline
        ends.append(len(points))
    kernel = _min_clearances_kernel(
        clear.distance, clear.cell, np.array(points, dtype=float), np.array(counts), np.array(ends)
    )
    return kernel.tolist()


@njit(cache=True)
def _min_clearances_kernel(distance, cell, points, counts, ends):
    """:func:`_min_clearance_kernel` of each polyline points[ends[m-1]:ends[m]] (counts aligned
    with the points: that of the segment each begins)."""
    out = np.empty(ends.shape[0])
    start = 0
    for m in range(ends.shape[0]):
        out[m] = _min_clearance_kernel(distance, cell, points[start : ends[m]], counts[start : ends[m] - 1])
        start = ends[m]
    return out


@njit(cache=True)
def _cell_clearance(distance, cell, x, y):
    """Clearance of the cell holding (x, y), clipped to the grid (floor division as numpy's)."""
    i = min(max(int(y // cell), 0), distance.shape[0] - 1)
    j = min(max(int(x // cell), 0), distance.shape[1] - 1)
    return distance[i, j]


@njit(cache=True)
def _min_clearance_kernel(distance, cell, polyline, counts):
    """The least clearance at the polyline's first point and at a + (b − a)·k/count, k = 1..count,
    along each segment a → b (the sample points of :func:`min_clearance_along`)."""
    best = _cell_clearance(distance, cell, polyline[0, 0], polyline[0, 1])
    for s in range(counts.shape[0]):
        best = _segment_clearance(
            distance,
            cell,
            polyline[s, 0],
            polyline[s, 1],
            polyline[s + 1, 0],
            polyline[s + 1, 1],
            counts[s],
            best,
        )
    return best


@njit(cache=True)
def _segment_clearance(distance, cell, ax, ay, bx, by, count, best):
    """``best`` and the clearance at a + (b − a)·k/count, k = 1..count, the least of them."""
    dx, dy = bx - ax, by - ay
    for k in range(1, count + 1):
        frac = k / count
        best = min(best, _cell_clearance(distance, cell, ax + dx * frac, ay + dy * frac))
    return best


def sample_count(a: Sequence[float], b: Sequence[float], cell: float) -> int:
    """Samples of the segment a → b, every half cell at most (``math.dist``: the cells read)."""
    return max(1, math.ceil(2.0 * math.dist(a, b) / cell))


# 2|b − a|/cell this close (relative) to an integer: the count is taken from ``math.dist`` (another
# norm's last bits could round it to the other side)
COUNT_DOUBT = 1e-9


@njit(cache=True)
def _doubtless_count(ax, ay, bx, by, cell):
    """:func:`sample_count` of a → b from a compiled norm, and whether that is certainly its
    value (2|b − a|/cell farther than :data:`COUNT_DOUBT` from an integer)."""
    q = 2.0 * math.sqrt((bx - ax) * (bx - ax) + (by - ay) * (by - ay)) / cell
    up = math.ceil(q)
    doubt = COUNT_DOUBT * max(q, 1.0)
    return max(1, int(up)), up - q > doubt and q - (up - 1.0) > doubt


@njit(cache=True)
def sight_check(distance, cell, state, lengths, wx, wy, tx, ty, c1):
    """:func:`sight_clearances` of the end-effector (state[0], state[1]), the platform centre
    (:func:`~mm_mujoco.lbcs.kinematics.body_centres`), the waypoint w and the target t (``c1``:
    :func:`sample_count` of w → t; waypoints on the grid often sit whole cells apart), the other
    counts compiled: (route, from e, from p, p_x, p_y, whether every count is certain; if not, the
    clearances are not computed and :func:`sample_count` must give the counts)."""
    p = body_centres(state, lengths)
    ex, ey, px, py = state[0], state[1], p[0, 0], p[0, 1]
    c0, ok0 = _doubtless_count(ex, ey, wx, wy, cell)
    c2, ok2 = _doubtless_count(ex, ey, tx, ty, cell)
    c3, ok3 = _doubtless_count(px, py, tx, ty, cell)
    if not (ok0 and ok2 and ok3):
        return math.nan, math.nan, math.nan, px, py, False
    route, from_e, from_p = sight_clearances(distance, cell, ex, ey, wx, wy, tx, ty, px, py, (c0, c1, c2, c3))
    return route, from_e, from_p, px, py, True


@njit(cache=True)
def sight_clearances(distance, cell, ex, ey, wx, wy, tx, ty, px, py, counts):
    """:func:`min_clearance_along` of the route e → w → t and of the lines e → t and p → t, in one
    compiled call on floats (``counts``: :func:`sample_count` of e → w, w → t, e → t, p → t)."""
    route = _segment_clearance(
        distance, cell, ex, ey, wx, wy, counts[0], _cell_clearance(distance, cell, ex, ey)
    )
    route = _segment_clearance(distance, cell, wx, wy, tx, ty, counts[1], route)
    from_e = _segment_clearance(
        distance, cell, ex, ey, tx, ty, counts[2], _cell_clearance(distance, cell, ex, ey)
    )
    from_p = _segment_clearance(
        distance, cell, px, py, tx, ty, counts[3], _cell_clearance(distance, cell, px, py)
    )
    return route, from_e, from_p


def cell_cost(distance: np.ndarray, inflation: float) -> np.ndarray:
    """Cost per unit length of each cell: rising as clearance shrinks, very high inside the
    inflation radius (and higher the deeper), so the cheapest path leaves an inflation at once."""
    d = np.maximum(distance, 1e-9)
    outside = 1.0 + CLEAR_WEIGHT * (inflation / np.maximum(d, inflation)) ** 2
    inside = INFLATION_COST * (2.0 - d / inflation)
    return np.where(d >= inflation, outside, inside)


def _grid_graph(cost: np.ndarray, blocked: np.ndarray, cell: float) -> coo_matrix:
    """The 8-connected graph over free cells, edge weight = length × mean cost of its ends."""
    ny, nx = cost.shape
    index = np.arange(ny * nx).reshape(ny, nx)
    rows, cols, weights = [], [], []
    for di, dj in _STEPS:
        i0, i1 = max(0, -di), ny - max(0, di)
        j0, j1 = max(0, -dj), nx - max(0, dj)
        a = (slice(i0, i1), slice(j0, j1))
        b = (slice(i0 + di, i1 + di), slice(j0 + dj, j1 + dj))
        free = ~blocked[a] & ~blocked[b]
        w = cell * math.hypot(di, dj) * 0.5 * (cost[a] + cost[b])
        rows.append(index[a][free])
        cols.append(index[b][free])
        weights.append(w[free])
    r, c, w = (np.concatenate(v) for v in (rows, cols, weights))
    return coo_matrix(
        (np.concatenate([w, w]), (np.concatenate([r, c]), np.concatenate([c, r]))), shape=(ny * nx, ny * nx)
    )


def _cell_of(point: np.ndarray, shape: tuple[int, int], cell: float) -> tuple[int, int]:
    i = min(shape[0] - 1, max(0, int(point[1] // cell)))
    j = min(shape[1] - 1, max(0, int(point[0] // cell)))
    return i, j


class RouteSearch:
    """Cheapest cell paths from one start over the planner's graph (:func:`cell_cost`, 8-connected):
    one Dijkstra, then the cost of and the path to any number of goals. ``free`` cells (the start's
    and any given points') are allowed even inside an obstacle."""

    def __init__(self, scenario: Scenario, settings: GuidanceSettings, start: np.ndarray, free=()) -> None:
        clear = clearance(scenario, settings.grid)
        inflation = float(scenario.radii[0]) + settings.margin
        cost = cell_cost(clear.distance, inflation)
        self.start, self.cell, self.shape = np.asarray(start, dtype=float), clear.cell, cost.shape
        blocked = clear.blocked.copy()
        for point in (self.start, *free):
            blocked[_cell_of(point, self.shape, self.cell)] = False  # the ends themselves are always allowed
        graph = _grid_graph(cost, blocked, clear.cell).tocsr()
        self._origin = int(np.ravel_multi_index(_cell_of(self.start, self.shape, self.cell), self.shape))
        self._dist, self._pred = dijkstra(graph, indices=self._origin, return_predecessors=True)

    def _index(self, goal: np.ndarray) -> int:
        return int(np.ravel_multi_index(_cell_of(goal, self.shape, self.cell), self.shape))

    def cost_to(self, goal: np.ndarray) -> float:
        """The cheapest path's cost (length × cell cost) to ``goal``'s cell; inf if unconnected."""
        return float(self._dist[self._index(goal)])

    def path_to(self, goal: np.ndarray) -> np.ndarray:
        """The cheapest cell-centre path (P, 2) to ``goal``, the exact start and goal its ends.
        Raises NoRouteError when they are not connected."""
        goal = np.asarray(goal, dtype=float)
        g_index = self._index(goal)
        if not math.isfinite(self._dist[g_index]):
            raise NoRouteError(
                f"guidance: no route from initial.ee {self.start.tolist()} to target.center {goal.tolist()} "
                "through free space"
            )
        chain: list[int] = [g_index]
        while chain[-1] != self._origin:
            chain.append(int(self._pred[chain[-1]]))
        ii, jj = np.unravel_index(np.array(chain[::-1]), self.shape)
        path = np.stack([(jj + 0.5) * self.cell, (ii + 0.5) * self.cell], axis=1)
        path[0], path[-1] = self.start, goal
        return path


def cell_path(scenario: Scenario, settings: GuidanceSettings) -> np.ndarray:
    """Cheapest cell-centre path (P, 2) from the end-effector's start to the target, with the
    exact start and target as its ends. Raises NoRouteError when they are not connected."""
    goal = scenario.target_center
    return RouteSearch(scenario, settings, scenario.initial_state[:2], free=(goal,)).path_to(goal)


def resample(path: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` of arc length along a polyline, ending at its last point; an
    intermediate point closer than spacing/2 to the end is dropped (it would be a stub leg)."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(arc[-1])
    waypoint_count(total, spacing)
    marks = np.arange(spacing, total - 0.5 * spacing, spacing)
    inner = np.stack([np.interp(marks, arc, path[:, 0]), np.interp(marks, arc, path[:, 1])], axis=1)
    return np.vstack([inner.reshape(-1, 2), path[-1:]])


def polyline_length(points: np.ndarray) -> float:
    """Total length of a polyline (P, 2) [m]."""
    return float(np.sum(np.hypot(*np.diff(points, axis=0).T))) if len(points) > 1 else 0.0


def plan_route(scenario: Scenario, settings: GuidanceSettings) -> Route:
    """The route of ``settings`` (grid, margin, spacing) for this scenario (see module doc)."""
    start_wall = time.perf_counter()
    check_size(scenario, settings)
    path = cell_path(scenario, settings)
    waypoints = resample(path, settings.spacing)
    return Route(path, waypoints, polyline_length(path), time.perf_counter() - start_wall)
