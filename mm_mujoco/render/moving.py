"""Moving obstacles in a video: each frame poses them at its time, and their tracks are drawn.

The obstacles' mocap bodies (:mod:`mm_mujoco.sim.moving`) are placed by the schedule of the run's
resolved scenario (:mod:`mm_mujoco.lbcs.motion`, pure functions of t), the same schedule the run
followed: :class:`ObstaclePlacer` gives each frame's ``mocap_pos`` / ``mocap_quat``, carried in its
:class:`~mm_mujoco.render.scene.FrameSpec`. :class:`TrackOverlay` draws each moving obstacle's
track over the whole run as a faint line on the floor, as Fig. 2 draws it
(:func:`mm_mujoco.report.moving.obstacle_tracks`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mm_mujoco.render.scene import LegendEntry, OverlayItems, Polyline
from mm_mujoco.report.moving import TRACK_POINTS, moving_indices, obstacle_tracks
from mm_mujoco.scenario import Scenario

TRACK_RGBA = (0.55, 0.2, 0.75, 0.45)  # faint purple: Fig. 2's track colour
_TRACK_WIDTH = 1 / 480  # line width [px] per pixel of frame height
_TRACK_LIFT = 0.015  # [m] above the floor


class ObstaclePlacer:
    """The mocap poses of a model's moving obstacles at time t (the model's mocap arrays,
    copied; the moving bodies written by :func:`mm_mujoco.sim.moving.place`)."""

    def __init__(self, model: Any, scenario: Scenario) -> None:
        from mm_mujoco.sim.moving import movers, obstacle_arrays, place

        self._place = place
        self._movers = movers(model, scenario, obstacle_arrays(scenario))
        bodies = [b for b in range(model.nbody) if model.body_mocapid[b] >= 0]
        self._pos = np.zeros((model.nmocap, 3))
        self._quat = np.zeros((model.nmocap, 4))
        for b in bodies:
            self._pos[model.body_mocapid[b]] = model.body_pos[b]
            self._quat[model.body_mocapid[b]] = model.body_quat[b]

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        pos, quat = self._pos.copy(), self._quat.copy()
        self._place(self._movers, float(t), pos, quat)
        return pos, quat


def obstacle_placer(model: Any, scenario: Scenario) -> ObstaclePlacer | None:
    """An :class:`ObstaclePlacer` when the scenario's obstacles move, else None (nothing to pose)."""
    return ObstaclePlacer(model, scenario) if scenario.moving else None


class TrackOverlay:
    """Each moving obstacle's track over the run (its reference point from t = 0 to the run's
    last sample), a faint line on the floor: the same in every frame."""

    def __init__(self, scenario: Scenario, points: int = TRACK_POINTS) -> None:
        self._scenario, self._points = scenario, points
        ell, rod = moving_indices(scenario)
        self.max_geoms = (len(ell) + len(rod)) * (points - 1)
        self._items: OverlayItems | None = None

    def legend(self) -> Sequence[LegendEntry]:
        return [LegendEntry("moving obstacle track", TRACK_RGBA)]

    def frame(self, samples: Any, index: int) -> OverlayItems:  # samples: overlays.Samples
        if self._items is None:
            t_end = float(samples.t[-1]) if len(samples.t) else 0.0
            lines = [
                Polyline(np.column_stack([track, np.full(len(track), _TRACK_LIFT)]), _TRACK_WIDTH, TRACK_RGBA)
                for track in obstacle_tracks(self._scenario, t_end, self._points)
            ]
            self._items = OverlayItems(tuple(lines))
        return self._items
