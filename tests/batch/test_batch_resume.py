"""Batches resume honestly: a torn results line is dropped and its run redone,
results.csv is rebuilt whole, error rows are retried on request and counted when kept, the lock
file goes when the batch ends, and a sweep too large is refused before anything runs."""

import csv
import fcntl
import json
import shutil
import time
from pathlib import Path

import pytest

from mm_mujoco.batch.runner import failed_row, read_rows, run_batch, run_task
from mm_mujoco.cli import main
from mm_mujoco.errors import ConfigError, MmError

TINY = {
    "workspace": {"width": 20.0, "height": 20.0},
    "target": {"center": [15.0, 14.0], "radius": 0.5},
    "obstacles": {"ellipses": [], "rods": []},
    "sim": {"t_max": 1.0},
}
SMALL = {"base": TINY, "sweep": {"gains.delta": [100.0, 500.0], "initial.v0": [0.5, 1.0]}, "run": {"backend": "ode"}}


def fails_run_0001_while_marked(task):
    """run-0001 fails (as a full disk would make it) while the folder of the batch folder holds FAIL."""
    if task.run_id == "run-0001" and (Path(task.runs_dir).parent.parent / "FAIL").exists():
        return failed_row(task, "error", "OSError: [Errno 28] No space left on device", 0.0)
    return run_task(task)


def _csv_ids(out):
    with (out / "results.csv").open() as fh:
        return [row["run_id"] for row in csv.DictReader(fh)]


def test_a_torn_last_line_is_dropped_and_its_run_redone(tmp_path):
    out = tmp_path / "b"
    run_batch(SMALL, out, workers=1, progress=False)
    jsonl = out / "results.jsonl"
    lines = jsonl.read_bytes().splitlines(keepends=True)
    assert b'"run-0003"' in lines[-1]  # one worker: rows are appended in run order
    jsonl.write_bytes(b"".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])  # killed mid-append
    shutil.rmtree(out / "runs" / "run-0003")  # (with its folder, so that the run must run again)
    result = run_batch(SMALL, out, workers=1, progress=False)
    rows = read_rows(out)
    assert [r["run_id"] for r in rows] == ["run-0000", "run-0001", "run-0002", "run-0003"]
    assert _csv_ids(out) == [r["run_id"] for r in rows]  # rebuilt from results.jsonl, whole
    assert all(line.endswith(b"\n") for line in jsonl.read_bytes().splitlines(keepends=True))
    assert (result.executed, result.skipped) == (1, 3) and result.torn_line_dropped


def test_error_rows_are_kept_and_counted_or_retried_on_request(tmp_path, capsys):
    out = tmp_path / "b"
    (tmp_path / "FAIL").touch()  # beside the batch folder: a batch refuses a folder of other files
    first = run_batch(SMALL, out, workers=1, progress=False, runner=fails_run_0001_while_marked)
    assert first.outcomes["error"] == 1
    (tmp_path / "FAIL").unlink()  # the disk was freed
    kept = run_batch(SMALL, out, workers=1, progress=False, runner=fails_run_0001_while_marked)
    assert (kept.executed, kept.kept_failed, kept.outcomes["error"]) == (0, 1, 1)
    retried = run_batch(SMALL, out, workers=1, progress=False, runner=fails_run_0001_while_marked,
                        retry_errors=True)  # fmt: skip
    assert (retried.executed, retried.kept_failed) == (1, 0) and "error" not in retried.outcomes
    assert len(read_rows(out)) == 4 and _csv_ids(out) == ["run-0000", "run-0001", "run-0002", "run-0003"]


@pytest.mark.e2e
def test_the_summary_line_says_how_many_error_rows_were_kept(tmp_path, capsys):
    batch = tmp_path / "b.yaml"
    batch.write_text("base: {sim: {t_max: 1.0}, obstacles: {ellipses: [], rods: []}}\n"
                     "sweep: {initial.v0: [0.5, 1.0]}\n")  # fmt: skip
    out = tmp_path / "out"
    run_batch(batch, out, workers=1, progress=False)
    first, second = (json.loads(line) for line in (out / "results.jsonl").read_text().splitlines())
    second.update(outcome="error", error="OSError: [Errno 28] No space left on device")
    (out / "results.jsonl").write_text(json.dumps(first) + "\n" + json.dumps(second) + "\n")
    capsys.readouterr()
    assert main(["batch", str(batch), "--out", str(out), "--workers", "1"]) == 0
    line = capsys.readouterr().out.strip()
    assert "(0 run now, 2 resumed)" in line
    assert "1 error/timeout_wall rows kept from before (--retry-errors reruns them)" in line
    assert main(["batch", str(batch), "--out", str(out), "--workers", "1", "--retry-errors"]) == 0
    line = capsys.readouterr().out.strip()
    assert "(1 run now, 1 resumed)" in line and "rows kept" not in line and "error" not in line


def test_the_batch_lock_is_removed_at_the_end_and_refuses_a_second_batch(tmp_path):
    out = tmp_path / "b"
    run_batch(SMALL, out, workers=1, progress=False)
    assert not (out / ".batch.lock").exists()
    with (out / ".batch.lock").open("w") as fh:  # another batch holds the documented lock file
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(MmError, match="is in use by another batch"):
            run_batch(SMALL, out, workers=1, progress=False)


@pytest.mark.parametrize(
    "sweep, message",
    [
        ({"source.random_seed": {"range": [0, 10**12]}}, "1e\\+12 values; a batch holds at most 10000 runs"),
        ({"gains.delta": {"range": [1, 501]}, "sim.t_max": {"range": [1, 401]}}, "200000 runs; a batch holds at most 10000"),
    ],
)  # fmt: skip
def test_a_sweep_too_large_is_refused_at_once(tmp_path, sweep, message):
    start = time.process_time()
    with pytest.raises(ConfigError, match=message):
        run_batch({"base": TINY, "sweep": sweep}, tmp_path / "b", progress=False)
    assert time.process_time() - start < 5.0  # main: a MemoryError, or a minute of silent validation
    assert not (tmp_path / "b").exists()
