"""The planned route in a video: an overlay (:class:`mm_mujoco.render.overlays.Overlay`) drawing
the route as a line on the ground, a marker per waypoint, the active one raised and brighter."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mm_mujoco.render.scene import Geom, LegendEntry, OverlayItems, Polyline
from mm_mujoco.scenario import Scenario

ROUTE_RGBA = (0.55, 0.3, 0.85, 0.9)
ACTIVE_RGBA = (0.75, 0.45, 1.0, 1.0)
_WIDTH = 1 / 400  # route line width [px] per pixel of frame height
_MARK = 0.006  # waypoint marker radius, × the workspace's larger side
_LIFT = 0.02  # [m] above the ground


class RouteOverlay:
    """The route (start → waypoints), its waypoints, and the active target of each sample
    (``target`` in the run's arrays; none marked when the run did not record it)."""

    def __init__(self, scenario: Scenario) -> None:
        waypoints = scenario.guidance.waypoints
        line = np.vstack([scenario.initial_state[:2], waypoints])
        self._line = Polyline(np.column_stack([line, np.full(len(line), _LIFT)]), _WIDTH, ROUTE_RGBA)
        self._radius = _MARK * float(np.max(scenario.workspace))
        self._marks = tuple(
            Geom("sphere", (self._radius,) * 3, (float(x), float(y), _LIFT), ROUTE_RGBA)
            for x, y in waypoints[:-1]
        )
        self.max_geoms = len(line) + len(self._marks) + 1

    def legend(self) -> Sequence[LegendEntry]:
        return [LegendEntry("planned route, active waypoint", ROUTE_RGBA)]

    def frame(self, samples, index: int) -> OverlayItems:  # samples: render_overlays.Samples
        geoms: list = [self._line, *self._marks]
        target = samples.arrays.get("target")
        if target is not None:
            x, y = (float(v) for v in target[index])
            big = 1.6 * self._radius
            geoms.append(Geom("sphere", (big, big, big), (x, y, _LIFT + big), ACTIVE_RGBA))
        return OverlayItems(tuple(geoms))
