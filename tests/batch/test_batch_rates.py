"""The rates-against-a-swept-key figure of a batch report, on a synthetic results table (no runs)."""

from __future__ import annotations

import json

import pytest

from mm_mujoco.batch.report import rates_file, sweep_positions, wilson_interval, write_report
from mm_mujoco.batch.spec import BatchRow, expand, load_batch

SPEEDS = [0.0, 0.5, 1.0]
# per speed, the outcomes of seeds 0..3
OUTCOMES = {
    0.0: ["reached", "reached", "reached", "stalled"],
    0.5: ["reached", "reached", "collision", "timeout_wall"],
    1.0: ["collision", "collision", "reached", "constraint_violation"],
}


def _batch(tmp_path, extra_axis=None):
    sweep = {
        "obstacles.random.seed": {"range": [0, 4]},
        "obstacles.random.moving": [{"fraction": 0.25, "speed": [v, v]} for v in SPEEDS],
    }
    if extra_axis:
        sweep.update(extra_axis)
    base = {"obstacles": {"random": {"seed": 0, "ellipses": 2, "rods": 2}}}
    spec = load_batch({"base": base, "sweep": sweep})
    tasks = expand(spec, tmp_path / "runs")
    rows = []
    for task in tasks:
        speed = task.values["obstacles.random.moving"]["speed"][0]
        outcome = OUTCOMES[speed][task.values["obstacles.random.seed"]]
        rows.append(
            BatchRow(task.run_id, task.values, outcome, t_final=None if outcome == "timeout_wall" else 9.0)
        )
    return spec, tasks, rows


def test_a_batch_sweeping_one_key_draws_its_arrival_and_collision_rates(tmp_path):
    spec, tasks, rows = _batch(tmp_path)
    summary = write_report(tmp_path, spec, tasks, rows)
    sweep = summary["rates_vs"]
    assert sweep["key"] == "obstacles.random.moving"
    assert sweep["x"] == SPEEDS and sweep["x_label"] == "obstacles.random.moving.speed"
    got = [(p["runs"], p["reached"], p["collision"]) for p in sweep["points"]]
    assert got == [(4, 3, 0), (4, 2, 1), (4, 1, 2)]
    assert sweep["points"][2]["collision_rate"] == 0.5
    assert sweep["points"][2]["collision_wilson95"] == pytest.approx(list(wilson_interval(2, 4)))
    assert sweep["points"][1]["arrival_wilson95"] == pytest.approx(list(wilson_interval(2, 4)))
    figure = tmp_path / "figures" / rates_file("obstacles.random.moving")
    assert figure.name == "rates_vs_obstacles.random.moving.png" and figure.stat().st_size > 0
    md = (tmp_path / "summary.md").read_text(encoding="utf-8")
    assert "| 4 | 1 | 25.0 % (" in md and f"`figures/{figure.name}`" in md
    assert json.loads((tmp_path / "summary.json").read_text())["rates_vs"]["points"][0]["reached"] == 3


def test_a_batch_sweeping_two_keys_has_no_rates_figure(tmp_path):
    spec, tasks, rows = _batch(tmp_path, {"gains.delta": [300.0, 500.0]})
    rows = [BatchRow(t.run_id, t.values, "reached", t_final=1.0) for t in tasks]
    summary = write_report(tmp_path, spec, tasks, rows)
    assert summary["rates_vs"] is None
    assert not list((tmp_path / "figures").glob("rates_vs_*.png"))


@pytest.mark.parametrize(
    ("values", "expected"),
    [
        ([100, 300.0], ([100.0, 300.0], "")),
        ([[0.1, 0.3], [0.5, 0.5]], ([0.2, 0.5], "")),
        (
            [{"fraction": 0.25, "speed": [0.0, 0.0]}, {"fraction": 0.25, "speed": [1.0, 1.0]}],
            ([0.0, 1.0], "speed"),
        ),
        ([{"fraction": 0.1, "speed": [0.0, 0.0]}, {"fraction": 0.2, "speed": [1.0, 1.0]}], None),  # two vary
        (["LSODA", "BDF"], None),
    ],
)
def test_sweep_positions_finds_the_one_number_that_varies(values, expected):
    assert sweep_positions(values) == expected
