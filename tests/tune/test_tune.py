"""``mm-mujoco tune``: the spec, a tiny study end to end, resumption, two processes on one SQLite
study, and the outputs."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time

import pytest

import mm_mujoco as mm
from mm_mujoco.batch.spec import BatchRow
from mm_mujoco.batch.workers import KeptWorker
from mm_mujoco.errors import ConfigError
from mm_mujoco.tune import load_tune, objective, run_tune
from mm_mujoco.tune.objective import evaluate, evaluate_task, hopeless, in_process, in_worker, score
from mm_mujoco.tune.report import choose, pareto

optuna = pytest.importorskip("optuna")

# a small, fast layout where a guided run arrives in 30-120 s of simulated time (< 2 s of CPU)
SMALL = {
    "workspace": {"width": 20.0, "height": 20.0},
    "target": {"center": [15.0, 14.0], "radius": 0.5},
    "obstacles": {"random": {"seed": 0, "ellipses": 3, "rods": 3}},
    "sim": {"t_max": 200.0},
    "guidance": {"mode": "route", "lookahead": 8.0, "pull": 4.0},
}


def tiny_spec(**extra):
    spec = {
        "base": SMALL,
        "search": {
            "gains.delta": {"low": 120.0, "high": 700.0, "log": True},
            "guidance.on_stall": {"choices": ["skip", "detour"]},
        },
        "seeds": {"train": [0, 1], "heldout": [50]},
        "budget": {"trials": 3},
        "prune": {"rung": 1, "min_rate": 0.0},
        "select": {"min_rate": 0.5},
    }
    spec.update(extra)
    return spec


def _csv(path):
    with path.open() as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune")
    return run_tune(tiny_spec(), out), out


def test_a_tiny_study_writes_every_output_consistently(tiny):
    result, out = tiny
    assert result.finished == 3
    for name in (
        "trials.csv",
        "pareto.png",
        "best.yaml",
        "tune.json",
        "summary.md",
        "index.html",
        "study.db",
    ):
        assert (out / name).is_file(), name
    rows = _csv(out / "trials.csv")
    assert [int(r["number"]) for r in rows] == [0, 1, 2]
    assert rows[0]["bundled"] == "True" and float(rows[0]["param.gains.delta"]) == 500.0  # the base's δ
    info = json.loads((out / "tune.json").read_text())
    assert info["trials"] == {"complete": 3}
    chosen = info["chosen"]
    row = rows[chosen["number"]]
    assert float(row["arrival_rate"]) == chosen["arrival_rate"] >= 0.5
    assert float(row["median_time"]) == pytest.approx(chosen["median_time"])
    # best.yaml is a ready config with the chosen values
    best = mm.load_scenario(str(out / "best.yaml"))
    assert best.delta[0] == pytest.approx(chosen["params"]["gains.delta"])
    assert best.guidance.on_stall == chosen["params"]["guidance.on_stall"]
    # the held-out batches: the chosen and the bundled settings on the seed no trial used
    for name in ("heldout", "heldout_bundled"):
        summary = json.loads((out / name / "summary.json").read_text())
        assert summary["runs"] == 1 and (out / name / "index.html").is_file()
        assert info["heldout"][name]["runs"] == 1
    page = (out / "index.html").read_text()
    assert "pareto.png" in page and "heldout/index.html" in page and "<script>alert" not in page


def test_a_rerun_resumes_the_study_and_grows_it(tiny, tmp_path):
    _, out = tiny
    before = _csv(out / "trials.csv")
    result = run_tune(tiny_spec(), out, trials=4, heldout=False)
    after = _csv(out / "trials.csv")
    assert result.finished == 4 and len(after) == 4
    assert after[:3] == before  # the earlier trials are the same trials
    again = run_tune(tiny_spec(), out, trials=4, heldout=False)  # the budget is met: nothing runs
    assert again.finished == 4 and len(_csv(out / "trials.csv")) == 4


def test_two_processes_share_one_sqlite_study(tmp_path):
    result = run_tune(tiny_spec(), tmp_path, trials=4, workers=2, heldout=False)
    study = optuna.load_study(study_name=result.info["study"], storage=f"sqlite:///{tmp_path / 'study.db'}")
    states = [t.state for t in study.trials]
    assert all(s == optuna.trial.TrialState.COMPLETE for s in states)
    assert 4 <= len(states) <= 5  # a process may start one trial as the other finishes the fourth
    assert len({t.number for t in study.trials}) == len(states)


def test_a_study_of_another_spec_is_not_resumed_into(tiny):
    _, out = tiny
    first = json.loads((out / "tune.json").read_text())["study"]
    storage = f"sqlite:///{out / 'study.db'}"
    trials_before = len(optuna.load_study(study_name=first, storage=storage).trials)
    other = tiny_spec(seeds={"train": [0, 2], "heldout": []})
    result = run_tune(other, out, trials=1, heldout=False)  # its own study in the same storage
    assert result.info["study"] != first and result.finished == 1
    # the first study gained no trial (its count depends on which tests used the fixture before)
    assert len(optuna.load_study(study_name=first, storage=storage).trials) == trials_before >= 3


def _row(seed, outcome, t=50.0):
    return BatchRow(run_id=f"s{seed}", values={"obstacles.random.seed": seed}, outcome=outcome, t_final=t)


def test_hopeless_trials_are_pruned_after_a_rung():
    spec = load_tune(
        tiny_spec(seeds={"train": [0, 1, 2, 3], "heldout": []}, prune={"rung": 2, "min_rate": 0.75})
    )
    assert hopeless(spec, score([_row(0, "reached"), _row(1, "collision")], 200.0))  # infeasible
    assert hopeless(spec, score([_row(0, "timeout"), _row(1, "stalled")], 200.0))  # at most 2/4 < 0.75
    assert not hopeless(spec, score([_row(0, "reached"), _row(1, "timeout")], 200.0))  # 3/4 still possible
    calls = []

    def rung(tasks, stop=None):  # a whole rung at once (as on Dask): stop is not consulted
        calls.append([t.values["obstacles.random.seed"] for t in tasks])
        return [_row(t.values["obstacles.random.seed"], "collision") for t in tasks]

    result, rows = evaluate(spec, {}, "t", 200.0, rung, lambda s: hopeless(spec, s))
    assert calls == [[0, 1]] and result.runs == 2 and result.failures == 2


def _fake_runs(monkeypatch, outcomes):
    """evaluate_task replaced: seed s ends as outcomes[s]; returns the seeds run, in order."""
    ran = []

    def fake(task):
        seed = task.values["obstacles.random.seed"]
        ran.append(seed)
        return _row(seed, outcomes[seed])

    monkeypatch.setattr(objective, "evaluate_task", fake)
    return ran


def test_a_local_rung_stops_at_the_run_that_makes_the_trial_hopeless(monkeypatch):
    spec = load_tune(
        tiny_spec(seeds={"train": [0, 1, 2, 3, 4, 5], "heldout": []}, prune={"rung": 3, "min_rate": 0.5})
    )
    ran = _fake_runs(monkeypatch, ["reached", "crawled", "reached", "reached", "reached", "reached"])
    result, _ = evaluate(spec, {}, "t", 200.0, in_process, lambda s: hopeless(spec, s))
    assert ran == [0, 1] and result.runs == 2 and result.failures == 1  # seed 2 is left unrun


def test_a_local_rung_stops_once_the_rate_is_out_of_reach(monkeypatch):
    spec = load_tune(
        tiny_spec(seeds={"train": [0, 1, 2, 3, 4, 5], "heldout": []}, prune={"rung": 3, "min_rate": 0.7})
    )
    ran = _fake_runs(monkeypatch, ["timeout", "stalled", "reached", "reached", "reached", "reached"])
    result, _ = evaluate(spec, {}, "t", 200.0, in_process, lambda s: hopeless(spec, s))
    assert ran == [0, 1] and result.reached == 0  # at most 4/6 < 0.7 after seed 1


def test_the_last_rung_runs_every_seed(monkeypatch):
    spec = load_tune(tiny_spec(seeds={"train": [0, 1, 2], "heldout": []}, prune={"rung": 2, "min_rate": 0.0}))
    ran = _fake_runs(monkeypatch, ["reached", "reached", "collision"])
    evaluate(spec, {}, "t", 200.0, in_process, lambda s: hopeless(spec, s))
    assert ran == [0, 1, 2]  # nothing left to save: the trial completes (infeasible)


def test_pareto_front_and_choice():
    spec = load_tune(tiny_spec(select={"min_rate": 0.9}))
    rows = [
        {
            "number": i,
            "state": "complete",
            "feasible": f,
            "arrival_rate": a,
            "median_time": m,
            "bundled": False,
        }
        for i, (f, a, m) in enumerate(
            [(True, 1.0, 90.0), (True, 0.9, 60.0), (True, 0.8, 70.0), (False, 1.0, 10.0), (True, 0.5, 30.0)]
        )
    ]
    assert [r["number"] for r in pareto(rows)] == [4, 1, 0]  # 2 is beaten by 1; 3 is infeasible
    assert choose(rows, spec)["number"] == 1  # the fastest at >= 0.9
    strict = load_tune(tiny_spec(select={"min_rate": 1.0}))
    assert choose(rows, strict)["number"] == 0


BAD = [
    ({"colour": 1}, "colour: unknown key"),
    ({"search": {}}, "search: empty"),
    ({"search": {"gains.delta": {"low": 500, "high": 100}}}, "search.gains.delta: low"),
    ({"search": {"gains.delta": {"low": 0, "high": 100, "log": True}}}, "search.gains.delta.log"),
    ({"search": {"gains.delta": {"low": 1, "high": 100, "type": "complex"}}}, "search.gains.delta.type"),
    ({"search": {"gains.delta": {"low": "a", "high": 100}}}, "search.gains.delta.low"),
    ({"search": {"gains.delta": {"high": 100}}}, "search.gains.delta.low: missing"),
    ({"search": {"guidance.on_stall": {"choices": []}}}, "search.guidance.on_stall.choices"),
    ({"search": {"guidance.pull": {"low": 0.5, "high": 2.0}}}, "search.guidance.pull: 0.5 does not load"),
    ({"search": {"guidance.on_stall": {"choices": ["skip", "wait"]}}}, "search.guidance.on_stall: 'wait'"),
    (
        {"search": {"gains.delta": {"low": 1, "high": 9, "spread": 2}}},
        "search.gains.delta.spread: unknown key",
    ),
    ({"seeds": {"train": [0, 1], "heldout": [1, 2]}}, "seeds.heldout: shares seeds"),
    ({"seeds": {"train": []}}, "seeds.train: empty"),
    ({"seeds": {"train": {"range": [0]}}}, "seeds.train.range"),
    ({"sampler": "grid"}, "sampler: 'grid'"),
    ({"objectives": ["speed"]}, "objectives: 'speed'"),
    ({"budget": {"trials": 0}}, "budget.trials: must be >= 1"),
    ({"prune": {"min_rate": 2}}, "prune.min_rate"),
    ({"select": {"min_rate": -1}}, "select.min_rate"),
    ({"run": {"backend": "gpu"}}, "run.backend"),
    ({"run": {"platform": "wheeled"}}, "run.platform: only with run.backend: mujoco"),
    ({"set": {"gains.delta": -1.0}}, "base: gains.delta"),
]


@pytest.mark.parametrize(("change", "fragment"), BAD, ids=[f for _, f in BAD])
def test_bad_specs_are_one_line_naming_the_key(change, fragment):
    with pytest.raises(ConfigError) as err:
        load_tune(tiny_spec(**change))
    assert fragment in str(err.value) and "\n" not in str(err.value)


def test_the_bundled_tune_specs_load():
    for name in ("paper_ode", "paper_wheeled", "car_ode", "car_wheeled"):
        spec = load_tune(mm.config.bundled_config_path(f"tune/{name}.yaml"))
        assert len(spec.train) == 20 and len(spec.heldout) == 100 and not set(spec.train) & set(spec.heldout)


@pytest.mark.e2e
def test_the_cli_refuses_a_bad_spec_in_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("base: {}\nsearch: {gains.delta: {low: 5, high: 1}}\nseeds: {train: [0]}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "mm_mujoco", "tune", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "search.gains.delta" in proc.stderr


def _trials(url):
    """The trials of the one study at ``url``, read without waiting on a lock."""
    storage = optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 0.5}})
    summaries = optuna.get_all_study_summaries(storage)
    return optuna.load_study(study_name=summaries[0].study_name, storage=storage).trials if summaries else []


def _beating(db, trial):
    """Whether ``trial`` has sent its first heartbeat (Optuna's table): a trial killed before it
    has none, so no later process can tell it from a live one."""
    import sqlite3

    with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.5) as con:
        query = "SELECT COUNT(*) FROM trial_heartbeats WHERE trial_id = ?"
        return con.execute(query, (trial._trial_id,)).fetchone()[0] > 0


@pytest.mark.e2e
def test_a_killed_tune_loses_only_its_running_trial(tmp_path, monkeypatch):
    """kill -9 mid-study: the next call marks the trial that was running failed (its heartbeat
    stopped) and carries on; every finished trial is kept."""
    import signal
    import time

    from mm_mujoco.tune import study as study_module

    spec_file = tmp_path / "tiny.json"
    spec_file.write_text(json.dumps(tiny_spec()))
    code = (
        "import json, sys; from mm_mujoco.tune import run_tune; "
        "run_tune(json.load(open(sys.argv[1])), sys.argv[2], trials=1000, heldout=False)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(spec_file), str(tmp_path / "out")])
    db = tmp_path / "out" / "study.db"
    storage = f"sqlite:///{db}"
    deadline = time.monotonic() + 600
    try:
        while time.monotonic() < deadline:
            time.sleep(0.5)
            if not db.is_file():
                continue
            proc.send_signal(signal.SIGSTOP)  # frozen while we look: the kill lands in the state seen
            try:
                trials = _trials(storage)
                states = [t.state for t in trials]
                running = states[-1] == optuna.trial.TrialState.RUNNING
                if optuna.trial.TrialState.COMPLETE in states and running and _beating(db, trials[-1]):
                    break
            except Exception:  # noqa: BLE001 -- frozen inside a write: look again later
                pass
            proc.send_signal(signal.SIGCONT)
        else:
            pytest.fail("the tune did not reach a complete and a running trial in time")
    finally:
        proc.kill()  # SIGKILL: no clean-up runs
        proc.wait()
    summaries = optuna.get_all_study_summaries(storage)
    killed = optuna.load_study(study_name=summaries[0].study_name, storage=storage).trials
    done = [t.number for t in killed if t.state == optuna.trial.TrialState.COMPLETE]
    running = [t.number for t in killed if t.state == optuna.trial.TrialState.RUNNING]
    assert done and running  # the kill left finished trials and a trial that was running
    monkeypatch.setattr(study_module, "GRACE_S", 1)
    time.sleep(2)
    result = run_tune(tiny_spec(), tmp_path / "out", trials=len(done) + 1, heldout=False)
    final = {
        t.number: t.state for t in optuna.load_study(study_name=result.info["study"], storage=storage).trials
    }
    assert all(final[n] == optuna.trial.TrialState.COMPLETE for n in done)  # kept
    assert all(final[n] == optuna.trial.TrialState.FAIL for n in running)  # lost: only those
    assert result.finished == len(done) + 1


@pytest.mark.slow
def test_a_tune_on_dask_runs_the_same_trials_as_locally(tmp_path):
    distributed = pytest.importorskip("distributed")
    local = run_tune(tiny_spec(), tmp_path / "local", trials=2, heldout=False)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        remote = run_tune(
            tiny_spec(),
            tmp_path / "dask",
            trials=2,
            heldout=False,
            executor="dask",
            address=cluster.scheduler_address,
        )
    keep = ("number", "state", "arrival_rate", "median_time", "param.gains.delta", "param.guidance.on_stall")
    rows = [
        [{k: r[k] for k in keep} for r in _csv(result.out_dir / "trials.csv")] for result in (local, remote)
    ]
    assert rows[0] == rows[1] and len(rows[0]) == 2
    assert (tmp_path / "dask" / "dask" / "results.jsonl").is_file()  # each rung was a batch on the cluster


def test_held_out_batches_follow_the_chosen_configuration(tmp_path):
    """A later call whose chosen configuration (or spec) differs starts its held-out batches afresh."""
    run_tune(tiny_spec(), tmp_path, trials=1)
    later = run_tune(tiny_spec(set={"sim.t_max": 150.0}), tmp_path, trials=1)
    for name in ("heldout", "heldout_bundled"):
        batch = json.loads((tmp_path / name / "tune_batch.json").read_text())
        assert batch["base"]["sim"]["t_max"] == 150.0 and later.info["heldout"][name]["runs"] == 1


def hangs_on_seed_1(task):
    """A trial's run as the tune runs it, but the run of layout 1 never finishes."""
    if task.values.get("obstacles.random.seed") == 1:
        time.sleep(600)
    return evaluate_task(task)


def test_a_local_trial_kills_a_run_past_its_wall_limit_and_goes_on():
    spec = load_tune(tiny_spec(run={"wall_limit_s": 2}, seeds={"train": [0, 1, 2], "heldout": [50]}))
    worker = KeptWorker(hangs_on_seed_1)
    try:
        values = {"gains.delta": 500.0, "guidance.on_stall": "detour"}
        result, rows = evaluate(spec, values, "t", 200.0, in_worker(worker))
    finally:
        worker.close()
    outcomes = {r.values["obstacles.random.seed"]: str(r.outcome) for r in rows}
    assert outcomes[1] == "timeout_wall" and "wall-clock limit of 2 s" in rows[1].error
    # seed 2 ran in a fresh process after the kill (a loaded machine may stop it at 2 s too)
    assert sorted(outcomes) == [0, 1, 2] and "error" not in outcomes.values()
    assert result.failures >= 1


def test_local_tune_trials_honour_run_wall_limit_s(tmp_path):
    """No run of a guided layout ends within a millisecond: each trial's first run is killed, the
    trial is infeasible and pruned after its first rung, in the spawned optimising process too
    (which must be allowed a worker process of its own)."""
    run_tune(tiny_spec(run={"wall_limit_s": 0.001}), tmp_path, trials=4, workers=2, heldout=False)
    trials = _trials(f"sqlite:///{tmp_path / 'study.db'}")
    assert len(trials) >= 4  # the two processes may each start one more before seeing the count
    assert {t.state for t in trials} == {optuna.trial.TrialState.PRUNED}
    for trial in trials:
        assert trial.user_attrs["outcomes"] == {"0": "timeout_wall"} and trial.user_attrs["failures"] == 1
