"""index.html per run folder, comparison and batch, checked in headless Chromium.

The browser tests take a screenshot and read the DOM after load: every image and the video report
``data-state="loaded"`` (set by the page's own script from naturalWidth / loadedmetadata), and the
text shows the outcome. Skipped, with the reason, where Debian's ``chromium`` is not installed
(``tools/setup-gl.sh --browser`` installs it).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import imageio.v3 as iio
import pytest

import mm_mujoco as mm
from mm_mujoco.report.html import INDEX, folder_kind, markdown_html, write_index

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed "
                                    "(bash tools/setup-gl.sh --browser)")  # fmt: skip
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run"]  # fmt: skip


def chromium(page: Path, profile: Path, *args: str) -> str:
    """Run headless Chromium on ``page`` (a fresh profile, no network); its stdout."""
    command = [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=8000", *args,
               page.resolve().as_uri()]  # fmt: skip
    return subprocess.run(command, capture_output=True, text=True, timeout=120, check=True).stdout


def check_page_in_browser(folder: Path, tmp_path: Path, expected_text: str) -> str:
    page = folder / INDEX
    shot = tmp_path / f"{folder.name}.png"
    chromium(page, tmp_path / "profile-shot", "--window-size=1280,1600", f"--screenshot={shot}")
    image = iio.imread(shot)
    assert image.shape[:2] == (1600, 1280) and image.std() > 10  # a page was drawn, not a blank
    dom = chromium(page, tmp_path / "profile-dom", "--dump-dom")
    states = re.findall(r'<(img|video)[^>]*data-state="(\w+)"', dom)
    tags = re.findall(r"<(img|video)\b", dom)
    assert states and len(states) == len(tags), "every image and video reports its state"
    assert all(state == "loaded" for _, state in states), states
    text = re.sub(r"<[^>]+>", "", dom)
    assert expected_text in re.sub(r"\s+", " ", text)
    return dom


def local_links(page: str) -> list[str]:
    return re.findall(r'(?:src|href|poster)="([^"]+)"', page)


# ---------------------------------------------------------------------------------------------
# without a browser
# ---------------------------------------------------------------------------------------------


def test_markdown_subset_becomes_html():
    text = "# Title\n\nA line with `code` and **bold**.\n\n- one\n- two\n\n| a | b |\n|---|---|\n| 1 | 2 |\n"
    page = markdown_html(text)
    assert "<h2>Title</h2>" in page
    assert "<code>code</code>" in page and "<b>bold</b>" in page
    assert "<ul><li>one</li><li>two</li></ul>" in page
    assert "<table><tr><th>a</th><th>b</th></tr><tr><td>1</td><td>2</td></tr></table>" in page


def test_markdown_escapes_html():
    assert "&lt;script&gt;" in markdown_html("<script>alert(1)</script>")


@pytest.fixture(scope="module")
def ode_run_dir(tmp_path_factory):
    from mm_mujoco.api import execute

    out = tmp_path_factory.mktemp("ode") / "run"
    scenario = mm.load_scenario(overrides=[("sim.t_max", 3.0)])
    execute(scenario, out, backend="ode")
    return out


def test_a_run_writes_its_index_with_the_outcome_figures_and_raw_files(ode_run_dir):
    page = (ode_run_dir / INDEX).read_text()
    assert folder_kind(ode_run_dir) == "run"
    assert 'id="outcome"' in page and "timeout" in page
    links = local_links(page)
    assert "summary.json" in links and "trajectory.npz" in links and "scenario.yaml" in links
    assert any(link.startswith("figures/") and link.endswith(".png") for link in links)
    for link in links:  # every link is relative and points at a file of the folder
        assert "://" not in link and not link.startswith("/")
        assert (ode_run_dir / link).is_file(), link
    assert "http" not in page.replace("http-equiv", "")  # no network assets


def test_index_refuses_a_folder_that_holds_no_results(tmp_path):
    with pytest.raises(ValueError, match="not a run, comparison or batch folder"):
        write_index(tmp_path)


# ---------------------------------------------------------------------------------------------
# in headless Chromium
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def mujoco_run_dir(tmp_path_factory):
    from mm_mujoco.api import execute

    out = tmp_path_factory.mktemp("mj") / "run"
    scenario = mm.load_scenario(overrides=[("sim.t_max", 2.0)])
    execute(scenario, out, backend="mujoco", video={"size": (320, 180), "speed": 2.0})
    return out


@needs_chromium
@pytest.mark.render
@pytest.mark.slow
def test_run_page_loads_its_video_and_figures_in_chromium(mujoco_run_dir, tmp_path):
    page = (mujoco_run_dir / INDEX).read_text()
    assert '<video controls preload="metadata" poster="poster.png"><source src="video.mp4"' in page
    dom = check_page_in_browser(mujoco_run_dir, tmp_path, "timeout — t_max = 2.0 s reached")
    assert len(re.findall(r"<img\b", dom)) >= 3  # keyframes and figures


@needs_chromium
@pytest.mark.slow
def test_ode_run_page_in_chromium(ode_run_dir, tmp_path):
    check_page_in_browser(ode_run_dir, tmp_path, "timeout — t_max = 3.0 s reached")


@needs_chromium
@pytest.mark.slow
def test_batch_page_in_chromium(tmp_path):
    from mm_mujoco.batch.runner import run_batch

    spec = {"base": {"sim": {"t_max": 0.5}}, "sweep": {"gains.delta": [1.0, 2.0]},
            "run": {"backend": "ode", "figures": False}}  # fmt: skip
    out = tmp_path / "batch"
    run_batch(spec, out, workers=1)
    write_index(out)
    assert folder_kind(out) == "batch"
    check_page_in_browser(out, tmp_path, "2 runs — timeout 2")


@needs_chromium
@pytest.mark.render
@pytest.mark.slow
def test_compare_page_in_chromium(tmp_path):
    from mm_mujoco.fidelity.compare import compare

    out = tmp_path / "compare"
    compare(mm.load_scenario(overrides=[("sim.t_max", 2.0)]), out, platforms=("ideal",))
    assert folder_kind(out) == "compare"
    dom = check_page_in_browser(out, tmp_path, "ideal: same outcome (timeout)")
    assert 'href="ode/index.html"' in dom and 'href="mujoco_ideal/index.html"' in dom
