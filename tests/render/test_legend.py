"""The video legend shows every entry, whatever their number: columns, then a smaller font.

The placement is pure (font metrics in, rectangles out) and is checked without GL; the render
tests draw one 1280x720 frame of a guided run, a car run and a ``discs`` video and read each
entry's colour swatch back from the pixels where the legend says it is.
"""

from __future__ import annotations

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco.render import video as render
from mm_mujoco.render.scene import (
    FontMetrics,
    Layout,
    Panel,
    View,
    legend_in,
    place_info,
    place_legend,
)  # fmt: skip

BIG = FontMetrics(150, 28, (14,) * 128)  # a 720p frame's font, 14 px per character
SMALL = FontMetrics(100, 18, (9,) * 128)


def _inside(box, rect):
    x, y, w, h = box
    left, bottom, width, height = rect
    return left <= x and bottom <= y and x + w <= left + width and y + h <= bottom + height


def _overlaps(a, b):
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]


def test_many_entries_go_in_columns_inside_the_rectangle():
    labels = [f"entry {k}" for k in range(11)]
    rect = (0, 0, 600, 120)
    placed = legend_in(labels, rect, SMALL)
    assert placed is not None and placed.shown == 11 and len(placed.rows) == 11
    assert len({x for x, _ in placed.rows}) == 3  # 11 rows of 20 px in 120 px: three columns
    assert _inside(placed.box, rect)
    for row in range(11):
        assert _inside(placed.swatch_rect(row), placed.box)
        assert _inside(placed.label_rect(row, SMALL.width(labels[row])), placed.box)


def test_a_legend_too_wide_for_the_big_font_takes_the_smaller_one():
    labels = [f"a legend entry {k}" for k in range(11)]
    rect = (0, 0, 544, 150)
    assert legend_in(labels, rect, BIG) is None
    placed = place_legend(labels, rect, (0, 0), [BIG, SMALL])
    assert placed is not None and placed.scale == SMALL.scale and placed.shown == 11


def test_a_frame_too_small_for_all_says_how_many_are_left_out():
    labels = [f"entry {k}" for k in range(11)]
    placed = place_legend(labels, (0, 0, 120, 50), (0, 0), [SMALL])
    assert placed is not None and 0 < placed.shown < 11
    assert len(placed.rows) == placed.shown + 1  # the last row reads "+k more"
    assert place_legend(labels, (0, 0, 120, 50), (0, 0), [SMALL], partial=False) is None


def test_split_layout_shrinks_the_text_only_when_the_legend_needs_its_room():
    info = (728, 8, 544, 287)  # the split layout's text-and-legend rectangle at 1280x720
    layout = Layout("split", (Panel((0, 0, 720, 720), View()),), info, legend_rect=info)
    rows = [(name, "0.00") for name in ("t", "distance to target", "v0", "steering angle", "gear")]
    few = place_info(rows[:3], ["target", "end-effector path"], layout, [BIG, SMALL])
    assert few[0] is BIG and few[1].scale == BIG.scale
    font, placed = place_info(rows, [f"legend entry number {k}" for k in range(11)], layout, [BIG, SMALL])
    assert placed is not None and placed.shown == 11 and _inside(placed.box, info)
    text = (info[0], info[1] + info[3] - font.text_box(rows)[1], *font.text_box(rows))
    assert not _overlaps(placed.box, text)


# ---------------------------------------------------------------------------------------------
# real videos: one frame each
# ---------------------------------------------------------------------------------------------


def _first_frame(config, discs, layout="split", size=(1280, 720)):
    """(legend entries, where they were placed, the frame top row first) of a video's first frame."""
    from mm_mujoco.render.overlays import Samples, end_effector_path, frame_spec
    from mm_mujoco.sim.mjcf import compile_model

    scenario = mm.load_scenario(config)
    model = compile_model(scenario)
    overlays = render.default_overlays(scenario, model)
    options = render.video_options(layout=layout, size=size, discs=discs)
    drawing = render.make_drawing(model, scenario, options, overlays)
    qpos = model.qpos0.copy()[None]
    state = scenario.initial_state[None]
    samples = Samples(scenario, np.zeros(1), qpos, end_effector_path(model, qpos), state[:, scenario.n + 3],
                      {"state": state})  # fmt: skip
    spec = frame_spec(samples, 0, overlays)
    with drawing.renderer() as renderer:
        _, placed = renderer.place_info(drawing.layouts[0], spec.rows, drawing.legend)
        frame = renderer.draw_frame(drawing.layouts[0], spec, drawing.legend)  # bottom row first
    return drawing.legend, placed, frame


@pytest.mark.render
@pytest.mark.parametrize(
    "config, discs, extra",
    [
        ("configs/paper_guided.yaml", False, {"planned route, active waypoint"}),
        ("configs/car_guided.yaml", False, {"steering (forward)", "steering (reverse)"}),
        ("configs/paper_3mm.yaml", True, {"protective discs"}),
        ("configs/car_guided.yaml", True, {"planned route, active waypoint", "protective discs"}),
    ],
)
def test_every_legend_entry_is_drawn_at_720p(config, discs, extra):
    entries, placed, frame = _first_frame(config, discs)
    assert extra <= {e.label for e in entries}
    assert placed is not None and placed.shown == len(entries) == len(placed.rows)
    assert _inside(placed.box, (0, 0, 1280, 720))
    for row, entry in enumerate(entries):
        x, y, w, h = placed.swatch_rect(row)
        swatch = frame[y + 1 : y + h - 1, x + 1 : x + w - 1].reshape(-1, 3).astype(int)
        expected = np.round(np.array(entry.rgba[:3]) * 255)
        assert np.abs(swatch - expected).max() <= 2, (entry.label, swatch[0], expected)


@pytest.mark.render
def test_the_inset_layout_shows_every_entry_of_a_car_video_with_discs():
    entries, placed, _ = _first_frame("configs/car_guided.yaml", True, "inset")
    assert len(entries) == 11 and placed is not None and placed.shown == 11
