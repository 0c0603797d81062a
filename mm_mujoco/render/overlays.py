"""What is drawn over the model in a video (the overlay hook of :mod:`mm_mujoco.render.video`).

An :class:`Overlay` turns the run's samples into each frame's scene geoms and text rows, in the
parent process; the frames are then drawn anywhere (:mod:`mm_mujoco.render.frames`). Built in
(:func:`default_overlays`): the target beacon, the end-effector path, the paper's text (t,
distance to the target, v0), the route of a guided run, the moving obstacles' tracks
(:mod:`mm_mujoco.render.moving`), and the overlays of the robot model
(:data:`mm_mujoco.render.steering.MODEL_OVERLAYS`: the car's steering and gear). Further overlays
implement the protocol and are passed as ``overlays=`` to the render entry points, or added to
:func:`default_overlays` when they belong in every video.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from mm_mujoco.errors import RenderError
from mm_mujoco.render.scene import (
    MARKER_RGBA,
    ROD_RGBA,
    FrameSpec,
    Geom,
    LegendEntry,
    Mocap,
    OverlayItems,
    Polyline,
    geom_colour,
    obstacle_geoms,
)
from mm_mujoco.render.steering import MODEL_OVERLAYS
from mm_mujoco.robot_models import model_of
from mm_mujoco.scenario import Scenario
from mm_mujoco.sim import names

TRAIL_CAP = 4000  # at most this many trail segments (user geoms) per frame
_TRAIL_STEP = 0.002  # trail point spacing, × the workspace's larger side
_TRAIL_WIDTH = 1 / 240  # trail line width [px] per pixel of frame height
_BEACON_HEIGHT = 0.1  # × the workspace's larger side

TARGET_RGBA = (0.1, 0.9, 0.2, 0.55)
BEACON_RGBA = (0.2, 1.0, 0.3, 0.28)
TRAIL_RGBA = (0.85, 0.1, 0.75, 1.0)


@dataclass(frozen=True)
class Samples:
    """What overlays read, per sample: time [s], qpos, end-effector (x, y, z) [m], v0 [m/s]
    (None when unknown), plus the scenario, the run's trajectory arrays (``state``, ``u``, and
    whatever the backend recorded, e.g. ``target``) and, when obstacles move, their mocap poses
    as a function of t (:class:`mm_mujoco.render.moving.ObstaclePlacer`)."""

    scenario: Scenario
    t: np.ndarray
    qpos: np.ndarray
    ee: np.ndarray
    v0: np.ndarray | None
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    mocap: Callable[[float], Mocap] | None = None  # the moving obstacles' mocap poses at t

    def mocap_at(self, index: int) -> Mocap | None:
        """The moving obstacles' mocap poses at sample ``index`` (None when none move)."""
        return None if self.mocap is None else self.mocap(float(self.t[index]))


class Overlay(Protocol):
    """Something drawn over the model in every frame (the hook for route waypoints, steering…).

    ``frame`` is called for the frames' sample indices in increasing order (an index may repeat);
    ``max_geoms`` bounds how many geoms one frame adds (Polyline: one per segment).
    """

    max_geoms: int

    def legend(self) -> Sequence[LegendEntry]: ...

    def frame(self, samples: Samples, index: int) -> OverlayItems: ...


class TargetOverlay:
    """The target: a translucent beacon over the target disc (and the disc, if the model has none)."""

    max_geoms = 2

    def __init__(self, scenario: Scenario, model_has_disc: bool) -> None:
        x, y = (float(v) for v in scenario.target_center)
        radius = float(scenario.target_radius)
        half = 0.5 * _BEACON_HEIGHT * float(np.max(scenario.workspace))
        geoms = [Geom("cylinder", (radius, half, 0.0), (x, y, half), BEACON_RGBA)]
        if not model_has_disc:
            geoms.append(Geom("cylinder", (radius, 0.005, 0.0), (x, y, 0.01), TARGET_RGBA))
        self._items = OverlayItems(tuple(geoms))

    def legend(self) -> Sequence[LegendEntry]:
        return [LegendEntry("target", TARGET_RGBA)]

    def frame(self, samples: Samples, index: int) -> OverlayItems:
        return self._items


class TrailOverlay:
    """The end-effector path so far: points at least a fixed spacing apart, thinned by half
    (deterministically, keeping the whole span) when over :data:`TRAIL_CAP`."""

    max_geoms = TRAIL_CAP + 1

    def __init__(self, scenario: Scenario) -> None:
        self._step = _TRAIL_STEP * float(np.max(scenario.workspace))  # [m]
        self._points: list[np.ndarray] = []
        self._done = -1

    def legend(self) -> Sequence[LegendEntry]:
        return [LegendEntry("end-effector path", TRAIL_RGBA)]

    def frame(self, samples: Samples, index: int) -> OverlayItems:
        for i in range(self._done + 1, index + 1):
            ee = samples.ee[i]
            if not self._points or np.hypot(*(ee[:2] - self._points[-1][:2])) >= self._step:
                self._points.append(ee)
                if len(self._points) > TRAIL_CAP:
                    self._points = self._points[::2]
        self._done = max(self._done, index)
        path = np.array([*self._points, samples.ee[index]])
        return OverlayItems((Polyline(path, _TRAIL_WIDTH, TRAIL_RGBA),))


class TextOverlay:
    """The paper's text: time, end-effector distance to the target centre, v0."""

    max_geoms = 0

    def legend(self) -> Sequence[LegendEntry]:
        return []

    def frame(self, samples: Samples, index: int) -> OverlayItems:
        distance = float(np.hypot(*(samples.ee[index][:2] - samples.scenario.target_center)))
        rows = [("t", f"{samples.t[index]:.2f} s"), ("distance to target", f"{distance:.2f} m")]
        if samples.v0 is not None:
            rows.append(("v0", f"{samples.v0[index]:.2f} m/s"))
        return OverlayItems(rows=tuple(rows))


def default_overlays(scenario: Scenario, model: Any, trail: bool = True) -> list[Overlay]:
    """The built-in overlays, in drawing order (add a new built-in here)."""
    import mujoco

    has_disc = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, names.TARGET) >= 0
    overlays: list[Overlay] = [TargetOverlay(scenario, has_disc), TextOverlay()]
    if trail:
        overlays.insert(1, TrailOverlay(scenario))
    if scenario.moving:  # each moving obstacle's track over the run
        from mm_mujoco.render.moving import TrackOverlay

        overlays.insert(1, TrackOverlay(scenario))
    if scenario.guidance.waypoints.size:  # a guided run: its route and active waypoint
        from mm_mujoco.render.route import RouteOverlay

        overlays.insert(1, RouteOverlay(scenario))
    state_names = model_of(scenario).state_names(scenario.n)
    overlays += [make(scenario, state_names) for make in MODEL_OVERLAYS.get(scenario.model, ())]
    return overlays


def model_legend(model: Any) -> list[LegendEntry]:
    """Legend entries in the colours the model is drawn with: platform, arm, and the obstacle kinds
    the workspace has."""
    entries = [
        LegendEntry("robot (platform)", geom_colour(model, model.geom(names.CHASSIS_BOX).id)),
        LegendEntry("robot position", MARKER_RGBA),
        LegendEntry("arm", geom_colour(model, model.geom(names.link(1)).id)),
    ]
    for kind in ("ellipse", "rod"):
        geoms = obstacle_geoms(model, kind)
        if geoms:
            rgba = tuple(float(v) for v in ROD_RGBA) if kind == "rod" else geom_colour(model, geoms[0])
            entries.append(LegendEntry(f"{kind} obstacle", rgba))  # type: ignore[arg-type]
    return entries


def disc_legend(model: Any) -> LegendEntry:
    return LegendEntry("protective discs", geom_colour(model, model.geom(names.disc(0)).id))


def frame_specs(
    samples: Samples, schedule: Sequence[tuple[int, int]], overlays: Sequence[Overlay]
) -> Iterator[FrameSpec]:
    """The spec of each scheduled sample (one per entry of ``schedule``, not per repeat)."""
    for index, _ in schedule:
        yield frame_spec(samples, index, overlays)


def frame_spec(samples: Samples, index: int, overlays: Sequence[Overlay]) -> FrameSpec:
    geoms: list[Geom | Polyline] = []
    rows: list[tuple[str, str]] = []
    for overlay in overlays:
        items = overlay.frame(samples, index)
        geoms += items.geoms
        rows += items.rows
    return FrameSpec(samples.qpos[index], tuple(geoms), tuple(rows), samples.mocap_at(index))


def end_effector_path(model: Any, qpos: np.ndarray) -> np.ndarray:
    """(T, 3) end-effector site position [m] for each qpos (kinematics only, no GL)."""
    import mujoco

    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, names.EE)
    if site < 0:
        raise RenderError("model: no site 'ee' (the end-effector) to draw the trail from")
    data = mujoco.MjData(model)
    ee = np.empty((len(qpos), 3))
    for i, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        ee[i] = data.site_xpos[site]
    return ee
