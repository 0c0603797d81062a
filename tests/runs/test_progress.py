"""Progress: the bar ends at the outcome; off a terminal, short lines every few seconds."""

from __future__ import annotations

import io
import time

from mm_mujoco.runs.progress import Progress, run_outcome


class _Run:
    outcome, t_final = "reached", 95.37


def test_bar_ends_full_at_the_outcome_not_at_the_share_of_t_max():
    stream = io.StringIO()
    bar = Progress("mujoco", 600.0, "sim s", stream=stream, bar=True, bound=True)
    for t in range(0, 96, 5):
        bar(float(t))
    bar.close(run_outcome(_Run()))
    text = stream.getvalue()
    last = text.replace("\r", "\n").strip().splitlines()[-1]
    assert "mujoco: reached at t = 95.4 s" in last
    assert "100%" in last and "16%" not in last


def test_off_a_terminal_a_line_every_interval_and_one_at_the_end():
    stream = io.StringIO()
    progress = Progress("render", 120, "frames", stream=stream, every_s=0.05, bar=False)
    for done in (10, 20, 30):
        progress.update(done)
        time.sleep(0.06)
        progress.update(done + 1)
    progress.close("120 frames")
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 4
    assert lines[0].startswith("render: ") and " of 120 frames (" in lines[0]
    assert lines[-1].startswith("render: 120 frames (")


def test_off_a_terminal_a_quick_step_prints_nothing():
    stream = io.StringIO()
    with Progress("ode", 600.0, "sim s", stream=stream, bar=False, bound=True) as progress:
        progress(1.0)
    assert stream.getvalue() == ""


def test_closing_twice_or_updating_after_close_prints_once():
    stream = io.StringIO()
    progress = Progress("x", 10, "sim s", stream=stream, every_s=0.0, bar=False, bound=True)
    progress.update(5.0)
    progress.close("stalled at t = 5.0 s")
    progress.update(6.0)
    progress.close("again")
    lines = stream.getvalue().splitlines()
    assert lines == [lines[0], lines[1]] and "5 of at most 10 sim s" in lines[0]
    assert lines[1].startswith("x: stalled at t = 5.0 s")
