"""What a newcomer reads first: a run's page in the paper's order, a compare page with one figures
section, and a steering figure whose legend hides no line."""

from __future__ import annotations

import json
import re

import matplotlib
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

import mm_mujoco as mm
from mm_mujoco.report import plots
from mm_mujoco.report.html import INDEX, write_index


def _fake_run_folder(folder, figures):
    (folder / "figures").mkdir(parents=True)
    summary = {"backend": "mujoco", "outcome": "reached", "message": "at rest in the target",
               "wall_time_s": 3.0, "startup_wall_s": 1.0, "simulation_wall_s": 2.0,
               "videos": {"video.mp4": {"frames": 3}}}  # fmt: skip
    (folder / "summary.json").write_text(json.dumps(summary))
    for name in figures:
        (folder / "figures" / name).write_bytes(b"")
    (folder / "video.mp4").write_bytes(b"")
    (folder / "keyframes.png").write_bytes(b"")


def test_a_run_page_leads_with_the_workspace_and_the_video_then_the_papers_order(tmp_path):
    paper = [*plots.FIGURE_FILES, plots.STEERING_FILE]
    _fake_run_folder(tmp_path, sorted([*paper, "extra.png"]))  # alphabetical on disk
    page = write_index(tmp_path).read_text()
    shown = re.findall(r'<(?:img|source) src="([^"]+)"', page)
    assert shown[:3] == ["figures/workspace.png", "video.mp4", "keyframes.png"]
    assert shown[3:] == [f"figures/{name}" for name in [*paper[1:], "extra.png"]]
    assert "Fig. 2: figures/workspace.png" in page and "Fig. 8: figures/link_controls.png" in page


def test_a_run_page_splits_the_wall_time_into_start_up_and_simulation(tmp_path):
    _fake_run_folder(tmp_path, ["workspace.png"])
    page = write_index(tmp_path).read_text()
    assert "<th>start-up wall time: model, numba compilation [s]</th><td>1</td>" in page
    assert "<th>simulation wall time [s]</th><td>2</td>" in page


@pytest.mark.render
def test_a_compare_page_has_one_figures_section_of_images(tmp_path, capsys):
    from mm_mujoco.cli import main

    out = tmp_path / "compare"
    args = ["compare", "--set", "sim.t_max=1.0", "--platform", "ideal", "--out", str(out)]
    assert main(args) == 0
    page = (out / INDEX).read_text()
    assert page.count("Figures</h2>") == 1
    section = page[page.index("Figures</h2>") :]
    for figure in sorted((out / "figures").glob("*.png")):
        assert f'src="figures/{figure.name}"' in section
    md = (out / "fidelity.md").read_text()
    assert "- [figures/paths.png](figures/paths.png)" in md  # fidelity.md links its figures
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "compare: run 1 of 2: ode/"
    assert re.fullmatch(r"compare: ode: timeout at t = 1\.0 s; wall [\d.]+ s \(start-up [\d.]+ s, "
                        r"simulation [\d.]+ s\)", err[1]), err[1]  # fmt: skip
    assert err[2] == "compare: run 2 of 2: mujoco_ideal/"
    assert err[-1] == "compare: measuring the fidelity, drawing its figures"


@pytest.fixture(scope="module")
def reversing_car_run():
    """An ODE car run that reverses (the target behind and to the left of the car)."""
    from helpers import chain_config

    raw = chain_config(3, target={"center": [1.0, 8.0], "radius": 0.5}, sim={"t_max": 40.0},
                       obstacles={"rods": [{"start": [8.0, 10.0], "end": [8.0, 12.0]}]})  # fmt: skip
    raw["robot"]["model"] = "car"
    raw["initial"].pop("omega")
    from mm_mujoco import api

    return api.simulate(mm.load_scenario(raw), "ode")


def test_the_steering_legend_sits_under_the_panels_and_names_every_line(reversing_car_run):
    with matplotlib.rc_context(plots.STYLE):
        fig = plots.steering_figure(reversing_car_run)
        FigureCanvasAgg(fig)
        fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    assert all(ax.get_legend() is None for ax in fig.axes)  # no legend inside an axes
    (legend,) = fig.legends
    labels = [text.get_text() for text in legend.get_texts()]
    assert sorted(labels) == sorted(
        ["φ", "±φ_s", "±φ_max", "reversing (v₀ < 0)", "gear σ (+1 forward, −1 reverse)"]
    )
    box = legend.get_window_extent(renderer)
    for ax in fig.axes:
        assert box.y1 < ax.get_tightbbox(renderer).y0  # below every panel and its tick labels
    assert box.x0 >= 0 and box.y0 >= 0 and box.x1 <= fig.bbox.x1  # inside the canvas
