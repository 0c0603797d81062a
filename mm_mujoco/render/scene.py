"""Drawing one video frame: the offscreen GL context, the panels of a layout, 3D overlays, text
and the legend (the layout/overlay half of :mod:`mm_mujoco.render.video`).

A frame is described by a :class:`FrameSpec` (the pose, the 3D overlay geoms, the text rows) that
the parent process computes; :class:`FrameRenderer` turns it into pixels in whichever process
holds the GL context. Everything is drawn by MuJoCo's renderer into one framebuffer before
read-back (``mjr_render`` per panel viewport, ``mjr_rectangle``/``mjr_label``/``mjr_overlay``
for the 2D parts); nothing is painted over pixels afterwards.

Layouts (:data:`LAYOUTS`): ``split`` — the whole workspace seen from above on the left, the
``chase`` camera (the robot and its arm close up) at the top right, the text and the legend
below it; ``inset`` — the fixed ``overview`` camera over the whole frame with the chase view
inset bottom right; ``single`` — one camera of the model over the whole frame.

The legend takes as many columns as its entries need, in the frame's font or, when that does not
fit, a smaller one (the split layout's text shrinks with it only when both need the room):
:func:`place_info`, the same for every frame of a video. A frame too small for every entry ends
the legend with a ``+k more`` row rather than leaving entries out silently.
"""

from __future__ import annotations

import copy
import importlib
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cache
from typing import Any, cast

import numpy as np

from mm_mujoco.errors import RenderError
from mm_mujoco.sim import names

GL_BACKENDS = ("egl", "osmesa")
LAYOUTS = ("split", "inset", "single")
CLOSE_CAMERA = names.CHASE  # the close-up view of split and inset: behind the chassis, arm in view
OVERVIEW_ELEVATION = -62.0  # [deg] the split layout's view of the workspace: steep, still 3D
SPLIT_LEFT = 0.5625  # share of the frame width of the split layout's workspace panel (720 of 1280)
SPLIT_CLOSE = 0.58  # share of the right column's height of the split layout's chase panel
INSET_SIDE = 0.32  # inset width, share of the frame width
PANEL_RGBA = (0.08, 0.09, 0.12, 1.0)  # background of the split layout's text column
BORDER_RGBA = (0.95, 0.95, 0.95, 1.0)
ROD_RGBA = np.array([0.1, 0.1, 0.12, 1.0], np.float32)  # rods drawn near-black on the light floor
MARKER_RGBA = (1.0, 0.85, 0.0, 0.5)  # the robot's marker under the platform in whole-workspace views
MARKER_SIDE = 0.025  # marker radius, × the workspace's larger side


# ---------------------------------------------------------------------------------------------
# what a frame shows (plain data: pickled to render workers)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Geom:
    """A scene geom added at render time: ``kind`` one of sphere, cylinder, box; ``size`` and
    ``pos`` as MuJoCo's (half-sizes [m], centre [m])."""

    kind: str
    size: tuple[float, float, float]
    pos: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Polyline:
    """Line segments joining consecutive (x, y, z) points [m], ``width`` pixels per pixel of frame
    height (lines, not capsules: a capsule is ~10³ triangles, 700 of them tripled llvmpipe's
    frame time)."""

    points: np.ndarray
    width: float
    rgba: tuple[float, float, float, float]


def _rgba(rgba: Sequence[float]) -> tuple[float, float, float, float]:
    """``rgba`` as the tuple a geom keeps (its length unchecked: MuJoCo reads four)."""
    return cast("tuple[float, float, float, float]", tuple(rgba))


@dataclass(frozen=True)
class OverlayItems:
    """An overlay's part of one frame: scene geoms (drawn in every panel) and text rows."""

    geoms: tuple[Geom | Polyline, ...] = ()
    rows: tuple[tuple[str, str], ...] = ()


@dataclass(frozen=True)
class LegendEntry:
    label: str
    rgba: tuple[float, float, float, float]


Mocap = tuple[np.ndarray, np.ndarray]  # (mocap_pos (nmocap, 3), mocap_quat (nmocap, 4)): moving obstacles


@dataclass(frozen=True)
class FrameSpec:
    """One frame: the pose, the overlay geoms (in every panel), the text rows (label, value), and
    the moving obstacles' mocap poses at the frame's time (None: the model's own, fixed obstacles)."""

    qpos: np.ndarray
    geoms: tuple[Geom | Polyline, ...] = ()
    rows: tuple[tuple[str, str], ...] = ()
    mocap: Mocap | None = None


@dataclass(frozen=True)
class View:
    """A camera: a fixed camera of the model by ``name``, or a free camera (``name`` None)."""

    name: str | None = None
    lookat: tuple[float, float, float] = (0.0, 0.0, 0.0)
    distance: float = 1.0
    azimuth: float = 90.0
    elevation: float = -45.0


@dataclass(frozen=True)
class Panel:
    rect: tuple[int, int, int, int]  # (left, bottom, width, height) [px], bottom-left origin
    view: View
    marker: float = 0.0  # [m] radius of the robot's marker disc (0: none): finds it in a wide view


@dataclass(frozen=True)
class Layout:
    """Where a frame's panels, text and legend go."""

    name: str
    panels: tuple[Panel, ...]
    text_rect: tuple[int, int, int, int]
    legend_rect: tuple[int, int, int, int] | None = None
    background: tuple[int, int, int, int] | None = None  # filled with PANEL_RGBA first
    borders: tuple[tuple[int, int, int, int], ...] = field(default_factory=tuple)


# ---------------------------------------------------------------------------------------------
# text and legend placement (pure: the font metrics in, rectangles out)
# ---------------------------------------------------------------------------------------------

FONT_SCALES = (300, 250, 200, 150, 100)  # MuJoCo's font scales, largest first (50 draws as 100)
VALUE_CHARS = 18  # text values reserve this many digits' width: the longest built-in value
# ("+12.3 deg (max 60)"), so the legend's place and font are the same in every frame


@dataclass(frozen=True)
class FontMetrics:
    """A font of MuJoCo's (an MjrContext's): its scale, character height and widths [px]."""

    scale: int
    height: int
    widths: tuple[int, ...]

    def width(self, text: str) -> int:
        w = self.widths
        return int(sum(w[ord(c)] if ord(c) < len(w) else w[ord("?")] for c in text))

    def text_box(self, rows: Sequence[tuple[str, str]]) -> tuple[int, int]:
        """(width, height) [px] that ``mjr_overlay`` takes for ``rows`` (MuJoCo's own spacing),
        each value at least :data:`VALUE_CHARS` digits wide."""
        if not rows:
            return 0, 0
        labels = max(self.width(label) for label, _ in rows)
        values = max(self.width(value) for _, value in [*rows, ("", "0" * VALUE_CHARS)])
        pad = self.height // 2
        return labels + values + 4 * pad, len(rows) * (self.height + pad // 2) + 2 * pad


@dataclass(frozen=True)
class LegendLayout:
    """Where a legend goes: its font, its box, the bottom-left corner of each row (the entries
    shown, then a last ``+k more`` row when the frame holds fewer than all), row height and
    swatch side [px]."""

    scale: int
    box: tuple[int, int, int, int]
    rows: tuple[tuple[int, int], ...]
    line: int
    swatch: int
    shown: int

    def label_rect(self, row: int, text_width: int) -> tuple[int, int, int, int]:
        x, y = self.rows[row]
        return (x + self.swatch * 2 - 2, y, text_width + 4, self.line)

    def swatch_rect(self, row: int) -> tuple[int, int, int, int]:
        x, y = self.rows[row]
        return (x + self.swatch // 2, y + (self.line - self.swatch) // 2, self.swatch, self.swatch)


def legend_in(
    labels: Sequence[str], area: tuple[int, int, int, int], font: FontMetrics
) -> LegendLayout | None:
    """Every label in as few balanced columns as ``area`` takes, right-aligned at its top; None
    when they do not fit."""
    left, bottom, width, height = area
    line = font.height + max(2, font.height // 6)
    swatch = max(4, font.height * 2 // 3)
    per_column = (height - swatch // 2) // line
    if not labels or per_column <= 0 or width <= 0:
        return None
    count = math.ceil(len(labels) / per_column)
    rows = math.ceil(len(labels) / count)  # balanced: 11 entries in 2 columns are 6 + 5
    columns = [labels[k : k + rows] for k in range(0, len(labels), rows)]
    widths = [swatch * 3 + max(font.width(label) for label in column) for column in columns]
    box_w, box_h = sum(widths), line * rows + swatch // 2
    if box_w > width:
        return None
    top, x = bottom + height, left + width - box_w
    places = []
    for column, column_w in zip(columns, widths, strict=True):
        places += [(x, top - swatch // 4 - (k + 1) * line) for k in range(len(column))]
        x += column_w
    return LegendLayout(
        font.scale,
        (left + width - box_w, top - box_h, box_w, box_h),
        tuple(places),
        line,
        swatch,
        len(labels),
    )


def place_legend(
    labels: Sequence[str],
    rect: tuple[int, int, int, int],
    beside: tuple[int, int],
    fonts: Sequence[FontMetrics],
    partial: bool = True,
) -> LegendLayout | None:
    """The legend in ``rect`` beside a text box of size ``beside`` at its top left, else under it,
    in the first of ``fonts`` (largest first) where every label fits. ``partial``: when none
    does, as many as fit in the last font and a row ``+k more``; None when not even that fits
    (a frame of a few hundred pixels)."""
    left, bottom, width, height = rect

    def areas(font: FontMetrics) -> list[tuple[int, int, int, int]]:
        gap = font.height // 2
        return [
            (left + beside[0] + gap, bottom, width - beside[0] - gap, height),
            (left, bottom, width, height - beside[1] - gap),
        ]

    for font in fonts:
        for area in areas(font):
            if (layout := legend_in(labels, area, font)) is not None:
                return layout
    if not partial or not fonts:
        return None
    for shown in range(len(labels) - 1, 0, -1):
        for area in areas(fonts[-1]):
            layout = legend_in([*labels[:shown], f"+{len(labels) - shown} more"], area, fonts[-1])
            if layout is not None:
                return replace(layout, shown=shown)
    return None


def place_info(
    rows: Sequence[tuple[str, str]], labels: Sequence[str], layout: Layout, fonts: Sequence[FontMetrics]
) -> tuple[FontMetrics, LegendLayout | None]:
    """The text's font and the legend's place for ``layout``: where the two share a rectangle
    (split), the largest fonts that hold both, the text's never smaller than the legend's."""
    if not labels or layout.legend_rect is None:
        return fonts[0], None
    if layout.legend_rect != layout.text_rect:
        return fonts[0], place_legend(labels, layout.legend_rect, (0, 0), fonts)
    for k, font in enumerate(fonts):
        placed = place_legend(labels, layout.legend_rect, font.text_box(rows), fonts[k:], partial=False)
        if placed is not None:
            return font, placed
    return fonts[-1], place_legend(labels, layout.legend_rect, fonts[-1].text_box(rows), fonts[-1:])


def workspace_view(workspace: Sequence[float] | np.ndarray, aspect: float, fovy: float) -> View:
    """A free camera that shows the whole workspace (η1 × η2 [m], walls included) from the −y side
    at :data:`OVERVIEW_ELEVATION`, in a viewport of width/height ``aspect``, vertical field
    ``fovy`` [deg]: the nearest distance at which every corner projects inside the viewport."""
    width, height = (float(v) for v in workspace)
    margin = 1.0  # [m] the walls and a little floor beyond them
    corners = np.array(
        [[x, y, z] for x in (-margin, width + margin) for y in (-margin, height + margin) for z in (0.0, 1.0)]
    )
    lookat = np.array([width / 2, height / 2, 0.0])
    el = math.radians(OVERVIEW_ELEVATION)
    forward = np.array([0.0, math.cos(el), math.sin(el)])  # azimuth 90: looking along +y, down
    right = np.array([1.0, 0.0, 0.0])
    up = np.cross(right, forward)
    tan_y = math.tan(math.radians(fovy) / 2) * 0.96  # 4 % of the frame left free at the edges
    tan_x = tan_y * aspect

    def fits(distance: float) -> bool:
        rel = corners - (lookat - distance * forward)
        depth = rel @ forward
        return bool(
            np.all(depth > 0)
            and np.all(np.abs(rel @ right) <= tan_x * depth)
            and np.all(np.abs(rel @ up) <= tan_y * depth)
        )

    low, high = 0.0, 10.0 * max(width, height) + 10.0
    for _ in range(50):  # bisection to well below a pixel
        mid = 0.5 * (low + high)
        low, high = (low, mid) if fits(mid) else (mid, high)
    return View(None, (width / 2, height / 2, 0.0), high, 90.0, OVERVIEW_ELEVATION)


def make_layout(
    name: str,
    size: tuple[int, int],
    workspace: Sequence[float] | np.ndarray,
    fovy: float,
    camera: str = names.OVERVIEW,
) -> Layout:
    """The panels of layout ``name`` (one of :data:`LAYOUTS`) for a frame of ``size`` (w, h)."""
    w, h = size
    pad = max(4, h // 90)
    marker = MARKER_SIDE * float(max(workspace))
    if name == "single":
        wide = marker if camera == names.OVERVIEW else 0.0
        return Layout(name, (Panel((0, 0, w, h), View(camera), wide),), (0, 0, w, h))
    if name == "inset":
        iw = int(w * INSET_SIDE) // 2 * 2
        ih = iw * 9 // 16
        inset = (w - iw - pad, pad, iw, ih)
        frame = (inset[0] - 2, inset[1] - 2, iw + 4, ih + 4)
        panels = (Panel((0, 0, w, h), View(names.OVERVIEW), marker), Panel(inset, View(CLOSE_CAMERA)))
        return Layout(
            name,
            panels,
            (0, 0, w, h),
            legend_rect=(w - iw - pad, h - h // 2, iw, h // 2 - pad),
            borders=(frame,),
        )
    if name != "split":
        raise RenderError(f"layout: {name!r} is not one of {', '.join(LAYOUTS)}")
    left = int(w * SPLIT_LEFT)
    right = w - left
    close_h = int(h * SPLIT_CLOSE)
    overview = Panel((0, 0, left, h), workspace_view(workspace, left / h, fovy), marker)
    close = Panel((left, h - close_h, right, close_h), View(CLOSE_CAMERA))
    info_h = h - close_h
    info = (left + pad, pad, right - 2 * pad, info_h - 2 * pad)  # the text, the legend beside or under it
    return Layout(name, (overview, close), info, legend_rect=info, background=(left, 0, right, info_h))


# ---------------------------------------------------------------------------------------------
# GL context
# ---------------------------------------------------------------------------------------------


def gl_order(gl: str | None) -> list[str]:
    """The backends to try: ``gl`` alone when given, else MUJOCO_GL first, then the other."""
    if gl is not None:
        return [gl]
    chosen = os.environ.get("MUJOCO_GL", "egl").strip().lower()
    if chosen not in GL_BACKENDS:
        raise RenderError(f"MUJOCO_GL: {chosen!r} cannot render headless; choose MUJOCO_GL=egl|osmesa")
    return [chosen] + [b for b in GL_BACKENDS if b != chosen]


def make_gl_context(width: int, height: int, gl: str | None = None) -> tuple[Any, str]:
    """A current offscreen GL context and the backend that made it.

    PyOpenGL binds one platform per process (the first that mujoco or we import), so a fallback
    to the other backend only works when nothing has rendered yet.

    Raises:
        RenderError: no backend could make a context (one line: each backend tried and why).
    """
    errors = []
    for backend in gl_order(gl):
        try:
            context = importlib.import_module(f"mujoco.{backend}").GLContext(width, height)
            context.make_current()
            return context, backend
        except Exception as exc:  # noqa: BLE001 — any failure here means "this backend cannot"
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            errors.append(f"{backend} ({reason[:160]})")
    raise RenderError(
        f"no OpenGL context: tried {'; '.join(errors)}; choose a backend with MUJOCO_GL=egl|osmesa "
        "set before start (EGL needs libegl1 + libgl1-mesa-dri, OSMesa needs libosmesa6)"
    )


def _font_scale(height: int) -> int:
    """Text size for a frame height: 50 % of MuJoCo's base font up to 240 px, then larger."""
    import mujoco

    scale = mujoco.mjtFontScale
    for limit, value in (
        (240, scale.mjFONTSCALE_50),
        (360, scale.mjFONTSCALE_100),
        (800, scale.mjFONTSCALE_150),
        (1200, scale.mjFONTSCALE_200),
    ):
        if height <= limit:
            return int(value)
    return int(scale.mjFONTSCALE_250)


# ---------------------------------------------------------------------------------------------
# the renderer
# ---------------------------------------------------------------------------------------------


class FrameRenderer:
    """Renders one model offscreen from a private MjData: set a qpos, build a panel's scene, add
    overlays, draw.

    The model is copied (its offscreen buffer enlarged to ``size`` when needed, rods recoloured
    for contrast), so the caller's model and data are only read.
    """

    def __init__(
        self, model: Any, size: tuple[int, int], *, gl: str | None = None, extra_geoms: int = 0
    ) -> None:
        import mujoco

        self._mj = mujoco
        self.width, self.height = size
        self.model = copy.copy(model)
        vis = self.model.vis.global_
        vis.offwidth, vis.offheight = max(vis.offwidth, self.width), max(vis.offheight, self.height)
        _recolour_rods(self.model)
        self.data = mujoco.MjData(self.model)
        self._gl, self.gl_backend = make_gl_context(self.width, self.height, gl)
        self._scale = _font_scale(self.height)
        self._context = mujoco.MjrContext(self.model, self._scale)
        self._fonts: dict[int, Any] = {}  # smaller fonts for the legend (contexts holding only fonts)
        self._plans: dict[Any, tuple[FontMetrics, LegendLayout | None]] = {}
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self.scene = mujoco.MjvScene(self.model, maxgeom=2 * self.model.ngeom + extra_geoms + 64)
        self.option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._camera = mujoco.MjvCamera()
        self._chassis = max(0, mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, names.CHASSIS))
        self.set_qpos(self.model.qpos0)

    @property
    def char_height(self) -> int:
        return int(self._context.charHeight)

    def text_width(self, text: str) -> int:
        return self.font_metrics(self._scale).width(text)

    def font(self, scale: int) -> Any:
        """The MjrContext whose font has ``scale``: the frame's own, else one holding only fonts
        (made once, on the frame's GL context)."""
        if scale == self._scale:
            return self._context
        if scale not in self._fonts:
            mj = self._mj
            self._gl.make_current()
            self._fonts[scale] = mj.MjrContext(_font_model(), scale)
            mj.mjr_setBuffer(mj.mjtFramebuffer.mjFB_OFFSCREEN, self._context)  # still draw into ours
        return self._fonts[scale]

    def font_metrics(self, scale: int) -> FontMetrics:
        context = self.font(scale)
        return FontMetrics(scale, int(context.charHeight), tuple(int(w) for w in context.charWidth))

    def fonts(self) -> list[FontMetrics]:
        """This frame's font, then each smaller one whose characters are smaller."""
        fonts = [self.font_metrics(self._scale)]
        for scale in FONT_SCALES:
            if scale < self._scale and (font := self.font_metrics(scale)).height < fonts[-1].height:
                fonts.append(font)
        return fonts

    def place_info(
        self, layout: Layout, rows: Sequence[tuple[str, str]], legend: Sequence[LegendEntry]
    ) -> tuple[FontMetrics, LegendLayout | None]:
        """The text's font and the legend's place in ``layout`` (:func:`place_info`); the same for
        every frame of a video (the rows' values count at a fixed width)."""
        key = (layout, tuple(label for label, _ in rows), tuple(e.label for e in legend))
        if key not in self._plans:
            self._plans[key] = place_info(rows, key[2], layout, self.fonts())
        return self._plans[key]

    def camera_id(self, name: str) -> int:
        cam = self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_CAMERA, name)
        if cam < 0:
            names = [self.model.camera(i).name for i in range(self.model.ncam)]
            raise RenderError(f"camera: the model has no camera {name!r} (it has {names})")
        return cam

    def set_qpos(self, qpos: np.ndarray, mocap: Mocap | None = None) -> None:
        """Pose the private data: positions (and the mocap bodies, when given), then what drawing
        needs (frames, COMs, cameras)."""
        mj = self._mj
        self.data.qpos[:] = qpos
        if mocap is not None:
            self.data.mocap_pos[:], self.data.mocap_quat[:] = mocap
        mj.mj_kinematics(self.model, self.data)
        mj.mj_comPos(self.model, self.data)
        mj.mj_camlight(self.model, self.data)

    def update_scene(self, camera: int | View, catmask: int | None = None) -> None:
        """Rebuild the scene's model geoms for a camera id or a :class:`View` (clears earlier
        user geoms)."""
        mj = self._mj
        cam = self._camera
        view = camera if isinstance(camera, View) else None
        if view is None or view.name is not None:
            cam.type = mj.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = camera if view is None else self.camera_id(cast(str, view.name))  # not None here
        else:
            cam.type = mj.mjtCamera.mjCAMERA_FREE
            cam.lookat[:] = view.lookat
            cam.distance, cam.azimuth, cam.elevation = view.distance, view.azimuth, view.elevation
        catmask = int(mj.mjtCatBit.mjCAT_ALL) if catmask is None else catmask
        mj.mjv_updateScene(self.model, self.data, self.option, None, cam, catmask, self.scene)

    def add_ghost(self, alpha: float) -> None:
        """Append the robot's geoms at the current pose, translucent (keyframe snapshots)."""
        mj = self._mj
        first = self.scene.ngeom
        mj.mjv_addGeoms(
            self.model, self.data, self.option, self._perturb, int(mj.mjtCatBit.mjCAT_DYNAMIC), self.scene
        )
        for j in range(first, self.scene.ngeom):
            self.scene.geoms[j].rgba[3] *= alpha

    def _next_geom(self) -> Any:
        if self.scene.ngeom >= self.scene.maxgeom:
            raise RenderError(f"scene: more than {self.scene.maxgeom} geoms to draw")
        geom = self.scene.geoms[self.scene.ngeom]
        self.scene.ngeom += 1
        return geom

    def add(self, item: Geom | Polyline) -> None:
        """Append one overlay item to the scene."""
        mj = self._mj
        if isinstance(item, Polyline):
            width = max(2.0, item.width * self.height)
            rgba = np.asarray(item.rgba, np.float32)
            line = mj.mjtGeom.mjGEOM_LINE
            for a, b in zip(item.points[:-1], item.points[1:], strict=True):
                geom = self._next_geom()
                mj.mjv_initGeom(geom, line, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba)
                mj.mjv_connector(geom, line, width, a, b)
            return
        kind = getattr(mj.mjtGeom, f"mjGEOM_{item.kind.upper()}")
        mj.mjv_initGeom(
            self._next_geom(),
            kind,
            np.asarray(item.size, float),
            np.asarray(item.pos, float),
            np.eye(3).ravel(),
            np.asarray(item.rgba, np.float32),
        )

    def add_disc(self, centre: Sequence[float], radius: float, z: float, rgba: Sequence[float]) -> None:
        """A flat translucent cylinder of ``radius`` [m] centred at (x, y, z)."""
        self.add(Geom("cylinder", (radius, 0.005, 0.0), (centre[0], centre[1], z), _rgba(rgba)))

    def add_polyline(self, points: np.ndarray, width: float, rgba: Sequence[float]) -> None:
        """Line segments ``width`` pixels wide joining consecutive (x, y, z) points [m]."""
        self.add(Polyline(np.asarray(points), width / self.height, _rgba(rgba)))

    def add_marker(self, radius: float) -> None:
        """A translucent disc of ``radius`` [m] on the floor under the platform."""
        x, y, _ = self.data.xpos[self._chassis]
        self.add(Geom("cylinder", (radius, 0.01, 0.0), (float(x), float(y), 0.02), MARKER_RGBA))

    # ---- drawing ---------------------------------------------------------------------------

    def render_scene(self, rect: tuple[int, int, int, int] | None = None) -> None:
        """Draw the current scene into ``rect`` (the whole frame when None)."""
        mj = self._mj
        self._gl.make_current()
        mj.mjr_render(self._rect if rect is None else mj.MjrRect(*rect), self.scene, self._context)

    def fill(self, rect: tuple[int, int, int, int], rgba: Sequence[float]) -> None:
        self._mj.mjr_rectangle(self._mj.MjrRect(*rect), *rgba)

    def overlay(
        self,
        rows: Sequence[tuple[str, str]],
        rect: tuple[int, int, int, int] | None = None,
        scale: int | None = None,
    ) -> None:
        """Two columns of text (labels, values) at the top left of ``rect`` (the whole frame), in
        the font of ``scale`` (the frame's)."""
        if not rows:
            return
        mj = self._mj
        labels, values = ("\n".join(column) for column in zip(*rows, strict=True))
        mj.mjr_overlay(
            mj.mjtFont.mjFONT_NORMAL,
            mj.mjtGridPos.mjGRID_TOPLEFT,
            self._rect if rect is None else mj.MjrRect(*rect),
            labels,
            values,
            self.font(self._scale if scale is None else scale),
        )

    def legend(self, entries: Sequence[LegendEntry], placed: LegendLayout) -> None:
        """Draw ``entries`` where :meth:`place_info` placed them: a colour swatch and a label each."""
        mj = self._mj
        font = self.font_metrics(placed.scale)
        context = self.font(placed.scale)
        self.fill(placed.box, (0.0, 0.0, 0.0, 0.55))
        labels = [e.label for e in entries[: placed.shown]]
        labels += [f"+{len(entries) - placed.shown} more"] * (len(placed.rows) - placed.shown)
        for row, label in enumerate(labels):
            if row < placed.shown:
                r, g, b, _ = entries[row].rgba
                self.fill(placed.swatch_rect(row), (r, g, b, 1.0))
            rect = mj.MjrRect(*placed.label_rect(row, font.width(label)))
            mj.mjr_label(rect, mj.mjtFont.mjFONT_NORMAL, label, 0, 0, 0, 0, 0.95, 0.95, 0.95, context)

    def read(self) -> np.ndarray:
        """The framebuffer's pixels, bottom row first."""
        pixels = np.empty((self.height, self.width, 3), np.uint8)
        self._mj.mjr_readPixels(pixels, None, self._rect, self._context)
        return pixels

    def draw(self, overlay: tuple[str, str] | None = None) -> np.ndarray:
        """Render the scene (and a text overlay: labels, values) over the whole frame; read back."""
        self.render_scene()
        if overlay is not None:
            self.overlay(list(zip(overlay[0].split("\n"), overlay[1].split("\n"), strict=True)))
        return self.read()

    def draw_frame(self, layout: Layout, spec: FrameSpec, legend: Sequence[LegendEntry] = ()) -> np.ndarray:
        """One frame of ``layout``: each panel's camera with the spec's overlay geoms, then the
        text rows and the legend. Returns the pixels, bottom row first."""
        self.set_qpos(spec.qpos, spec.mocap)
        if layout.background is not None:
            self.fill(layout.background, PANEL_RGBA)
        for panel in layout.panels:
            self.update_scene(panel.view)
            for item in spec.geoms:
                self.add(item)
            if panel.marker > 0:
                self.add_marker(panel.marker)
            if panel is not layout.panels[0]:
                for border in layout.borders:
                    self.fill(border, BORDER_RGBA)
            self.render_scene(panel.rect)
        text_font, placed = self.place_info(layout, spec.rows, legend)
        self.overlay(spec.rows, layout.text_rect, text_font.scale)
        if placed is not None:
            self.legend(legend, placed)
        return self.read()

    def segmentation(self) -> np.ndarray:
        """(h, w) geom id per pixel for the current scene (−1 for background), top row first."""
        mj = self._mj
        flags = self.scene.flags
        saved = flags.copy()
        flags[mj.mjtRndFlag.mjRND_SEGMENT] = 1
        flags[mj.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            pixels = self.draw().astype(np.int64)
        finally:
            flags[:] = saved
        colour_id = pixels[..., 0] + 256 * pixels[..., 1] + 65536 * pixels[..., 2]
        lookup = np.full(self.scene.ngeom + 1, -1, np.int64)  # colour id = segid + 1, 0 = none
        for j in range(self.scene.ngeom):
            geom = self.scene.geoms[j]
            if geom.segid >= 0 and geom.objtype == mj.mjtObj.mjOBJ_GEOM:
                lookup[geom.segid + 1] = geom.objid
        return np.flipud(lookup[colour_id.clip(0, self.scene.ngeom)])

    def close(self) -> None:
        if self._context is not None:
            self._gl.make_current()
            for context in self._fonts.values():
                context.free()
            self._context.free()
            self._context = None
            self._gl.free()

    def __enter__(self) -> FrameRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@cache
def _font_model() -> Any:
    """An empty model: the MjrContext of a smaller font needs no textures or meshes."""
    import mujoco

    return mujoco.MjModel.from_xml_string("<mujoco/>")


def obstacle_geoms(model: Any, kind: str) -> list[int]:
    """Ids of the obstacle geoms of ``kind``: ``rod`` (capsules) or ``ellipse`` (meshes), fixed
    ones (of the static body, where walls are boxes) and moving ones (of mocap bodies)."""
    import mujoco

    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, names.ENVIRONMENT)
    geom_type = {"rod": mujoco.mjtGeom.mjGEOM_CAPSULE, "ellipse": mujoco.mjtGeom.mjGEOM_MESH}[kind]
    return [
        i
        for i in range(model.ngeom)
        if (model.geom_bodyid[i] == body or model.body_mocapid[model.geom_bodyid[i]] >= 0)
        and model.geom_type[i] == geom_type
    ]


def _recolour_rods(model: Any) -> None:
    """Rods near-black in the render copy: grey capsules a few pixels wide vanish on the checker
    floor. Only colours change (geom_rgba is used once the material is unset)."""
    for i in obstacle_geoms(model, "rod"):
        model.geom_matid[i] = -1
        model.geom_rgba[i] = ROD_RGBA


def geom_colour(model: Any, geom: int) -> tuple[float, float, float, float]:
    """The rgba a geom is drawn with: its material's, else its own."""
    mat = int(model.geom_matid[geom])
    values = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[geom]
    return (float(values[0]), float(values[1]), float(values[2]), float(values[3]))
