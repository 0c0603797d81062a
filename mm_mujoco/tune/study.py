"""The Optuna study of a tune: storage, samplers, parallel trials, resumption.

The study lives in an Optuna RDB storage: ``DIR/study.db`` (SQLite) by default, or any URL
(``postgresql://user@host/db``) that several machines share. A rerun with the same spec loads the
study and runs trials until it holds ``budget.trials`` finished (complete or pruned) ones, so
``--trials`` above the count already there grows it. Trials send a heartbeat; a trial whose
process was killed (kill -9) is marked failed by the next process that optimises the study and
does not count, so a kill loses at most the trials that were running.

Locally, ``--workers N`` runs N optimising processes on the one storage (each trial's seeds in
its own process, or under a ``run.wall_limit_s`` in a worker process it keeps and kills past the
limit); with ``executor: dask`` one process optimises and each rung of a trial is a
batch on the cluster.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mm_mujoco.batch.workers import KeptWorker
from mm_mujoco.config.load import load_scenario
from mm_mujoco.errors import ConfigError
from mm_mujoco.scenario import scenario_to_dict
from mm_mujoco.tune.objective import (
    RungRunner,
    Score,
    evaluate,
    evaluate_task,
    hopeless,
    in_process,
    in_worker,
    on_dask,
)
from mm_mujoco.tune.spec import TuneSpec

STUDY_FILE = "study.db"
HEARTBEAT_S, GRACE_S = 20, 60  # a trial silent for GRACE_S is a killed one
BUNDLED_ATTR = "bundled"  # user attr of the trial enqueued with the base config's own values


def optuna_module() -> Any:
    try:
        import optuna
    except ImportError:
        raise ConfigError("tune: needs optuna (pip install 'mm_mujoco[tune]')") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def storage_url(out: Path, storage: str | None) -> str:
    return storage or f"sqlite:///{(out / STUDY_FILE).resolve()}"


def spec_hash(spec: TuneSpec) -> str:
    """What a resumed study must share with the spec: everything but the budget."""
    raw = {k: v for k, v in spec.raw.items() if k != "budget"}
    text = json.dumps({"raw": raw, "base": spec.base}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _storage(url: str) -> Any:
    optuna = optuna_module()
    kwargs: dict[str, Any] = {"connect_args": {"timeout": 120}} if url.startswith("sqlite") else {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # heartbeat is marked experimental
            return optuna.storages.RDBStorage(
                url, engine_kwargs=kwargs, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S
            )
    except Exception as exc:  # noqa: BLE001 -- a bad URL or an unreachable server, in one line
        raise ConfigError(f"storage: cannot open {_public(url)} ({type(exc).__name__}: {exc})") from None


def _public(url: str) -> str:
    """The URL without its password (written to tune.json and messages)."""
    head, sep, tail = url.partition("://")
    if sep and "@" in tail:
        user, _, host = tail.rpartition("@")
        return f"{head}://{user.split(':')[0]}:***@{host}" if ":" in user else url
    return url


def _sampler(spec: TuneSpec, offset: int) -> Any:
    """The spec's sampler; each optimising process gets its own seed (else they would all
    suggest the same values). Feasible: no run in FAILURES (``failures`` ≤ 0)."""
    optuna = optuna_module()
    seed = spec.sampler_seed + offset
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # constraints_func is marked experimental
        if spec.sampler == "nsga2":
            return optuna.samplers.NSGAIISampler(seed=seed, constraints_func=constraints)
        return optuna.samplers.TPESampler(seed=seed, constraints_func=constraints)


def constraints(trial: Any) -> list[float]:
    """Optuna's constraint: the runs that failed (feasible when ≤ 0)."""
    return [float(trial.user_attrs.get("failures", 1))]


def open_study(spec: TuneSpec, url: str, offset: int = 0) -> Any:
    """Create or load the study (refusing one made from another spec)."""
    optuna = optuna_module()
    name = f"mm-tune-{spec_hash(spec)}"
    study = optuna.create_study(
        storage=_storage(url),
        study_name=name,
        directions=spec.directions,
        sampler=_sampler(spec, offset),
        load_if_exists=True,
    )
    return study


def bundled_values(spec: TuneSpec) -> dict[str, Any] | None:
    """The base config's own value of every searched key (the bundled settings), or None when one
    is not a single scalar (a per-element list with different entries)."""
    resolved = scenario_to_dict(
        load_scenario(spec.base, overrides=list(spec.overrides({}, spec.train[0]).items()))
    )
    values = {}
    for param in spec.params:
        value = _dotted(spec.config({}), param.key)
        value = _dotted(resolved, param.key) if value is None else value
        if isinstance(value, list) and value and all(v == value[0] for v in value):
            value = value[0]
        if isinstance(value, (list, dict)) or value is None:
            return None
        values[param.key] = value
    return values


def _dotted(raw: Mapping[str, Any], key: str) -> Any:
    node: Any = raw
    for part in key.split("."):
        if isinstance(node, Mapping) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            return None
    return node


def t_max_of(spec: TuneSpec) -> float:
    scenario = load_scenario(spec.base, overrides=list(spec.overrides({}, spec.train[0]).items()))
    return float(scenario.sim.t_max)


def objective(spec: TuneSpec, run_rung: RungRunner, t_max: float) -> Any:
    """The Optuna objective: the trial's values → a batch over the training seeds → its score."""
    optuna = optuna_module()

    def evaluate_trial(trial: Any) -> tuple[float, ...]:
        values = {p.key: p.suggest(trial) for p in spec.params}
        pruned = False

        def on_rung(partial: Score) -> bool:
            nonlocal pruned
            pruned = spec.rung > 0 and hopeless(spec, partial)
            return pruned

        result, rows = evaluate(spec, values, f"trial{trial.number}", t_max, run_rung, on_rung)
        for key, value in {**_attrs(result, rows), "pid": os.getpid()}.items():
            trial.set_user_attr(key, value)
        if pruned:
            raise optuna.TrialPruned(
                f"after {result.runs} seeds: {result.reached} arrived, {result.failures} failed"
            )
        return tuple(result.value(name) for name in spec.objectives)

    return evaluate_trial


def _attrs(result: Score, rows: list) -> dict[str, Any]:
    return {
        "runs": result.runs,
        "reached": result.reached,
        "failures": result.failures,
        "arrival_rate": result.arrival_rate,
        "median_time": result.median_time,
        "outcomes": {str(r.values.get("obstacles.random.seed")): str(r.outcome) for r in rows},
    }


def finished(study: Any) -> int:
    """Trials that count towards the budget: complete or pruned."""
    optuna = optuna_module()
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return len(study.get_trials(deepcopy=False, states=states))


def optimise(
    spec: TuneSpec,
    url: str,
    total: int,
    offset: int = 0,
    executor: str = "process",
    workers: int = 1,
    address: str | None = None,
    scratch: Path | None = None,
) -> None:
    """Run trials on the study until it holds ``total`` finished ones (one optimising process)."""
    optuna = optuna_module()
    study = open_study(spec, url, offset)
    left = total - finished(study)
    if left <= 0:
        return
    kept = KeptWorker(evaluate_task) if executor != "dask" and spec.wall_limit_s else None
    run_rung: RungRunner = in_process if kept is None else in_worker(kept)
    if executor == "dask":
        run_rung = on_dask(scratch or Path("."), workers, address)
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    try:
        study.optimize(
            objective(spec, run_rung, t_max_of(spec)),
            n_trials=left,
            callbacks=[optuna.study.MaxTrialsCallback(total, states=states)],
        )
    finally:
        if kept is not None:
            kept.close()


def prepare(spec: TuneSpec, url: str) -> Any:
    """Open the study; a new one gets the bundled settings as its first trial (the mark on the
    front, and a sampler that starts from them)."""
    study = open_study(spec, url)
    if not study.get_trials(deepcopy=False):
        values = bundled_values(spec)
        if values is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a bundled value outside its searched range
                study.enqueue_trial(values, user_attrs={BUNDLED_ATTR: True})
    return study


def run_trials(
    spec: TuneSpec,
    url: str,
    total: int,
    workers: int = 1,
    executor: str = "process",
    address: str | None = None,
    scratch: Path | None = None,
) -> Any:
    """Optimise until ``total`` trials are finished: ``workers`` processes locally (this one and
    workers − 1 spawned), or this one process feeding a Dask cluster. Returns the study."""
    study = prepare(spec, url)
    if executor == "dask":
        optimise(spec, url, total, 0, "dask", workers, address, scratch)
        return study
    ctx = mp.get_context("spawn")
    # not daemonic: under a wall limit each helper starts a worker process of its own
    helpers = [
        ctx.Process(target=optimise, args=(spec, url, total, i), name=f"mm-tune-{i}")
        for i in range(1, workers)
    ]
    for proc in helpers:
        proc.start()
    try:
        optimise(spec, url, total, 0)
    finally:
        for proc in helpers:
            proc.join()
    failed = [p.exitcode for p in helpers if p.exitcode]
    if failed:
        raise RuntimeError(f"a tune worker process failed (exit codes {failed})")
    return study
