"""Every figure of a comparison and of a batch fits its canvas, and no legend hides plotted data
where a free corner would hold it (no cut title, no legend over the data).

The figures are caught on their way to ``save_figure`` and drawn once more here: matplotlib's tight
bounding box of all artists must lie inside the figure; for each legend inside an axes, when the
legend covers plotted points (line vertices, scatter offsets, bars) while some corner of that axes
holds a legend-sized box free of them, the legend belongs there; when none does, it belongs outside
the axes. The comparison is the bundled paper scenario's (both platforms), as the README shows it.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import Collection
from matplotlib.legend import Legend
from matplotlib.patches import Rectangle

import mm_mujoco as mm
import mm_mujoco.fidelity.report
import mm_mujoco.report.plots
from mm_mujoco.runs.rundir import published_name

PAD = 1.0  # [px] rounding slack


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """({figure file name: what the checks read}, the folder) of one compare (two platforms) and
    one batch with a sweep."""
    from mm_mujoco.batch.runner import run_batch
    from mm_mujoco.fidelity.compare import compare

    figures, real = {}, mm_mujoco.report.plots.save_figure
    monkey = pytest.MonkeyPatch()

    def keep(fig, path):
        FigureCanvasAgg(fig)
        fig.canvas.draw()
        figures[f"{published_name(path.parent.parent)}/{path.name}"] = _snapshot(fig)  # written in a stage
        return real(fig, path)

    monkey.setattr(mm_mujoco.report.plots, "save_figure", keep)
    monkey.setattr(mm_mujoco.fidelity.report, "save_figure", keep)
    try:
        root = tmp_path_factory.mktemp("figures")
        scenario = mm.load_scenario()  # the paper run: its seven-entry error legend had no free corner
        compare(scenario, root / "compare", platforms=("wheeled", "ideal"))
        spec = {"base": {"sim": {"t_max": 1.0}}, "sweep": {"obstacles.random.seed": [1, 2, 3],
                "gains.delta": [1.0, 2.0]}, "run": {"backend": "ode"}}  # fmt: skip
        run_batch(spec, root / "batch", workers=1, progress=False)
    finally:
        monkey.undo()
    return figures, root


@pytest.fixture(scope="module")
def captured(outputs):
    return outputs[0]


def _snapshot(fig):
    """What the checks need, read before save_figure clears the figure."""
    renderer = fig.canvas.get_renderer()
    tight = fig.get_tightbbox(renderer)
    axes = []
    for ax in fig.axes:
        legend = ax.get_legend()
        inside = legend is not None and _inside_axes(legend, ax, renderer)
        axes.append({
            "title": ax.get_title(),
            "box": ax.get_window_extent(renderer).frozen(),
            "legend": legend.get_window_extent(renderer).frozen() if inside else None,
            "points": _data_points(ax),
        })  # fmt: skip
    return {"tight": tight.frozen(), "size": fig.bbox_inches.frozen(), "axes": axes,
            "texts": [(t.get_text(), t.get_fontsize()) for ax in fig.axes for t in ax.texts]}  # fmt: skip


def _inside_axes(legend: Legend, ax, renderer) -> bool:
    box, frame = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
    return (
        box.x0 >= frame.x0 - PAD
        and box.x1 <= frame.x1 + PAD
        and box.y0 >= frame.y0 - PAD
        and box.y1 <= frame.y1 + PAD
    )


def _data_points(ax) -> np.ndarray:
    """Display coordinates of what the axes plots: line vertices, collection offsets, bar tops."""
    points = [line.get_transform().transform(line.get_xydata()) for line in ax.get_lines()
              if len(line.get_xydata()) and line.get_visible()]  # fmt: skip
    for artist in ax.collections:
        if isinstance(artist, Collection) and len(artist.get_offsets()):
            points.append(artist.get_offset_transform().transform(artist.get_offsets()))
    for patch in ax.patches:
        if isinstance(patch, Rectangle) and patch.get_height() != 0:
            box = patch.get_window_extent()
            points.append(np.array([[box.x0, box.y1], [box.x1, box.y1], [(box.x0 + box.x1) / 2, box.y1]]))
    if not points:
        return np.zeros((0, 2))
    every = np.concatenate(points)
    return every[np.all(np.isfinite(every), axis=1)]


def _count_in(points: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> int:
    return int(
        np.sum((points[:, 0] >= x0) & (points[:, 0] <= x1) & (points[:, 1] >= y0) & (points[:, 1] <= y1))
    )


def test_a_compare_and_a_batch_draw_their_figures(captured):
    names = {name.split("/")[-1] for name in captured}
    assert {"paths.png", "errors.png", "lyapunov.png", "speeds_controls.png"} <= names
    assert {"success_rate.png", "layouts.png", "distributions.png"} <= names


def test_no_artist_falls_outside_the_canvas(captured):
    cut = {}
    for name, fig in captured.items():
        tight, size = fig["tight"], fig["size"]
        if (
            tight.x0 < -PAD / 100
            or tight.y0 < -PAD / 100
            or tight.x1 > size.x1 + PAD / 100
            or tight.y1 > size.y1 + PAD / 100
        ):
            cut[name] = (
                round(tight.x0, 2),
                round(tight.y0, 2),
                round(tight.x1, 2),
                round(tight.y1, 2),
                size.x1,
                size.y1,
            )
    assert not cut, f"artists outside the figure (tight bbox vs size, inches): {cut}"


def test_legends_leave_the_data_visible_where_a_corner_is_free(captured):
    bad = {}
    for name, fig in captured.items():
        for ax in fig["axes"]:
            legend, points = ax["legend"], ax["points"]
            if legend is None or not len(points):
                continue
            covered = _count_in(points, legend.x0, legend.y0, legend.x1, legend.y1)
            if covered == 0:
                continue
            frame, w, h = ax["box"], legend.width, legend.height
            corners = [
                (frame.x0, frame.y0),
                (frame.x1 - w, frame.y0),
                (frame.x0, frame.y1 - h),
                (frame.x1 - w, frame.y1 - h),
            ]
            free = [c for c in corners if _count_in(points, c[0], c[1], c[0] + w, c[1] + h) == 0]
            # a free corner: the legend belongs there; none: it belongs outside the axes
            bad[f"{name}: {ax['title'] or 'axes'}"] = (
                covered,
                "a corner is free" if free else "no corner free",
            )
    assert not bad, f"legends over plotted points (points covered, corners): {bad}"


def test_batch_layout_titles_show_the_swept_values(captured):
    layouts = next(fig for name, fig in captured.items() if name.endswith("layouts.png"))
    titles = [ax["title"] for ax in layouts["axes"] if ax["title"]]
    assert titles and all(t.startswith("seed ") and ", delta " in t for t in titles), titles


def test_deviation_marks_on_the_paths_read_at_a_glance(captured):
    marks = [
        (text, size)
        for text, size in captured["compare/paths.png"]["texts"]
        if re.fullmatch(r"[wi]\d+", text)
    ]
    assert marks, "the paper comparison marks its large deviation (w1)"
    assert all(size >= 11 for _, size in marks), marks


def test_fidelity_report_opens_with_one_verdict_line_per_platform_in_plain_units(outputs):
    md = (outputs[1] / "compare" / "fidelity.md").read_text().splitlines()
    assert md[0].startswith("# Physics fidelity")
    wheeled, ideal = md[2], md[3]
    assert re.fullmatch(
        r"- \*\*wheeled\*\*: same outcome \(reached\), follows the ideal path within 0\.\d+ m, "
        r"0\.\d\d s behind after the start-up saturation \(t = 0\.0–0\.\d s\)",
        wheeled,
    ), wheeled
    assert re.fullmatch(
        r"- \*\*ideal\*\*: same outcome \(reached\), agrees with the ideal run in space and time "
        r"\(within [\d.]+ (m|mm)\)",
        ideal,
    ), ideal
    table_end = max(i for i, line in enumerate(md) if line.startswith("|"))
    prose = "\n".join(md[table_end + 1 :])
    assert not re.search(r"\de[+-]\d", prose), "sentences read 0.26 mm, not 2.58e-04 m"
