"""Drawing a guided run's route and leg switches on the run figures (matplotlib, no pyplot).

Building blocks that :mod:`mm_mujoco.report.plots` calls; both draw nothing for an unguided run.
"""

from __future__ import annotations

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes

from mm_mujoco.scenario import Scenario

ROUTE_GID = "route"  # gid of the route line and the waypoint markers
SWITCH_GID = "switch"  # gid of every leg-switch marker on a time axis


def draw_route(ax: Axes, scenario: Scenario) -> list[Artist]:
    """The route as the legs follow it (start, then waypoint to waypoint) and its waypoints."""
    waypoints = scenario.guidance.waypoints
    if not waypoints.size:
        return []
    line = np.vstack([scenario.initial_state[:2], waypoints])
    artists: list[Artist] = []
    artists += ax.plot(
        *line.T, ":", color="tab:purple", lw=1.2, zorder=3.5, gid=ROUTE_GID, label="planned route"
    )
    artists += ax.plot(
        *waypoints[:-1].T,
        "o",
        color="tab:purple",
        ms=3.0,
        mfc="white",
        zorder=3.6,
        gid=ROUTE_GID,
        label=f"waypoints ({len(waypoints) - 1} + target)",
    )
    return artists


def switch_times(summary: dict) -> np.ndarray:
    """The leg switch times [s] recorded in a run's summary (empty for an unguided run)."""
    return np.asarray(summary.get("switch_times") or [], dtype=float)


def mark_switches(ax: Axes, times: np.ndarray, label: bool = True) -> list[Artist]:
    """Thin vertical lines at the leg switch times (L is the active leg's: it jumps there)."""
    artists: list[Artist] = []
    for i, t in enumerate(np.unique(times)):  # hand-overs past several waypoints share a time
        artists.append(
            ax.axvline(
                t,
                color="tab:purple",
                lw=0.6,
                alpha=0.5,
                zorder=0.5,
                gid=SWITCH_GID,
                label="leg switch" if label and i == 0 else None,
            )
        )
    return artists
