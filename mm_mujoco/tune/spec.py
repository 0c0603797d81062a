"""The tune spec (``mm-mujoco tune TUNE.yaml``): what is searched, on which runs, for what.

A tune YAML has these top-level keys and no others:

- ``base``: a scenario file (relative to the tune file) or an inline scenario mapping;
- ``set`` (optional): ``{dotted.key: value}`` fixed for every trial and the held-out runs;
- ``run`` (optional): ``backend`` (ode | mujoco), ``platform`` (wheeled | ideal), ``model``
  (``robot.model``: paper | car) and ``wall_limit_s`` (a run's wall-clock limit [s], locally and on Dask);
- ``search``: ``{dotted.key: {low, high[, log][, step][, type: float | int]} | {choices: [...]}}``;
- ``seeds``: ``train`` and ``heldout``, each a list or ``{range: [start, stop]}`` of
  ``obstacles.random.seed`` values, disjoint;
- ``objectives`` (optional): a subset of ``arrival_rate`` (maximised) and ``median_time``
  (minimised; the median time to target of the runs that arrived), default both;
- ``sampler`` (optional): ``tpe`` (default) or ``nsga2``; ``sampler_seed`` (optional, default 0);
- ``budget`` (optional): ``trials`` (default 40);
- ``prune`` (optional): ``rung`` (seeds per rung, default 5; 0: never prune) and ``min_rate``
  (default 0.5): after each rung a trial with a failed run, or one that cannot reach ``min_rate``
  even if every remaining seed arrives, is pruned;
- ``select`` (optional): ``min_rate`` (default 0.95): the chosen configuration is the fastest
  feasible trial with at least this arrival rate (else the feasible trial arriving most often).

Every key is checked before any run starts; a bad one is a one-line ConfigError naming it.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mm_mujoco.batch.spec import read_base
from mm_mujoco.config.bounds import integer
from mm_mujoco.config.load import load_scenario, load_yaml, set_dotted
from mm_mujoco.errors import ConfigError, UnknownKeyError

TUNE_KEYS = (
    "base",
    "set",
    "run",
    "search",
    "seeds",
    "objectives",
    "sampler",
    "sampler_seed",
    "budget",
    "prune",
    "select",
)
RUN_KEYS = ("backend", "platform", "model", "wall_limit_s")
OBJECTIVES = {"arrival_rate": "maximize", "median_time": "minimize"}
SAMPLERS = ("tpe", "nsga2")
SEED_KEY = "obstacles.random.seed"
_FLOAT_KEYS = ("low", "high", "log", "step", "type")


@dataclass(frozen=True)
class Param:
    """One searched key: a float or int range (``log``, ``step``) or a list of ``choices``."""

    key: str
    kind: str  # float | int | categorical
    low: float | int | None = None
    high: float | int | None = None
    log: bool = False
    step: float | int | None = None
    choices: tuple[Any, ...] = ()

    def suggest(self, trial: Any) -> Any:
        """The trial's value (Optuna's ``suggest_*``)."""
        if self.kind == "categorical":
            return trial.suggest_categorical(self.key, list(self.choices))
        if self.kind == "int":
            return trial.suggest_int(self.key, self.low, self.high, log=self.log, step=self.step or 1)
        return trial.suggest_float(self.key, self.low, self.high, log=self.log, step=self.step)

    def extremes(self) -> list[Any]:
        """The values a scenario must accept for the range to be valid."""
        return list(self.choices) if self.kind == "categorical" else [self.low, self.high]


@dataclass(frozen=True)
class TuneSpec:
    """A parsed tune file (see the module doc)."""

    source: str
    base: dict[str, Any]
    fixed: dict[str, Any]
    backend: str
    platform: str | None
    wall_limit_s: float | None
    params: tuple[Param, ...]
    train: tuple[int, ...]
    heldout: tuple[int, ...]
    objectives: tuple[str, ...]
    sampler: str
    sampler_seed: int
    trials: int
    rung: int
    min_rate: float
    select_rate: float
    raw: dict[str, Any] = field(repr=False)

    @property
    def directions(self) -> list[str]:
        return [OBJECTIVES[name] for name in self.objectives]

    def overrides(self, values: Mapping[str, Any], seed: int) -> dict[str, Any]:
        """The dotted overrides of one run: the fixed keys, the trial's values, the layout seed."""
        return {**self.fixed, **values, SEED_KEY: seed}

    def config(self, values: Mapping[str, Any]) -> dict[str, Any]:
        """The base scenario mapping with the fixed keys and ``values`` applied (a ready config)."""
        raw = copy.deepcopy(self.base)
        for key, value in {**self.fixed, **values}.items():
            set_dotted(raw, key, value)
        return raw


def load_tune(source: str | Path | Mapping[str, Any], base_dir: str | Path | None = None) -> TuneSpec:
    """Read and check a tune file (or mapping); every key is validated, every searched range's
    ends are loaded as scenarios (so a bad range fails here, not in trial 17).

    Raises:
        ConfigError: one line naming the key (``search.gains.delta.low``, ``seeds.heldout``).
    """
    if isinstance(source, Mapping):
        raw, where, folder = copy.deepcopy(dict(source)), "<mapping>", Path(base_dir or ".")
    else:
        path = Path(source)
        raw, where, folder = load_yaml(path), str(path), path.resolve().parent
    _known(raw, TUNE_KEYS, "")
    if "base" not in raw:
        raise ConfigError("base: missing; give a scenario file or an inline scenario mapping")
    base = read_base(raw["base"], folder)
    run = _mapping(raw.get("run", {}), "run")
    _known(run, RUN_KEYS, "run")
    fixed = dict(_mapping(raw.get("set", {}), "set"))
    if run.get("model") is not None:
        fixed["robot.model"] = run["model"]
    backend, platform = run.get("backend", "ode"), run.get("platform")
    if backend not in ("ode", "mujoco"):
        raise ConfigError(f"run.backend: {backend!r} is not one of ode, mujoco")
    if platform is not None and backend != "mujoco":
        raise ConfigError("run.platform: only with run.backend: mujoco")
    limit = run.get("wall_limit_s")
    if limit is not None and not (_is_number(limit) and limit > 0):
        raise ConfigError(f"run.wall_limit_s: expected a positive number of seconds, got {limit!r}")
    search = _mapping(raw.get("search"), "search")
    if not search:
        raise ConfigError(
            "search: empty; give at least one dotted.key: {low: .., high: ..} or {choices: [..]}"
        )
    params = tuple(_param(str(k), v) for k, v in search.items())
    seeds = _mapping(raw.get("seeds"), "seeds")
    _known(seeds, ("train", "heldout"), "seeds")
    train, heldout = (
        _seeds(seeds.get("train"), "seeds.train"),
        _seeds(seeds.get("heldout", []), "seeds.heldout"),
    )
    if not train:
        raise ConfigError("seeds.train: empty; give a list or {range: [start, stop]}")
    if set(train) & set(heldout):
        raise ConfigError(
            f"seeds.heldout: shares seeds with seeds.train ({sorted(set(train) & set(heldout))[:5]})"
        )
    spec = TuneSpec(
        source=where,
        base=base,
        fixed=fixed,
        backend=backend,
        platform=platform,
        wall_limit_s=limit,
        params=params,
        train=train,
        heldout=heldout,
        objectives=_objectives(raw.get("objectives")),
        sampler=_choice(raw.get("sampler", "tpe"), SAMPLERS, "sampler"),
        sampler_seed=integer(raw.get("sampler_seed", 0), "sampler_seed"),
        trials=_budget(raw.get("budget", {})),
        **_prune(raw.get("prune", {})),
        select_rate=_rate(
            _sub(raw.get("select", {}), "select", ("min_rate",)).get("min_rate", 0.95), "select.min_rate"
        ),
        raw=raw,
    )
    _check_loads(spec)
    return spec


# ---------------------------------------------------------------------------------------------
# pieces
# ---------------------------------------------------------------------------------------------


def _known(block: Mapping[str, Any], allowed: Sequence[str], path: str) -> None:
    for key in block:
        if key not in allowed:
            where = f"{path}.{key}" if path else str(key)
            raise UnknownKeyError(f"{where}: unknown key; allowed here: {', '.join(allowed)}")


def _mapping(value: Any, path: str) -> Mapping[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{path}: expected a mapping, got {value!r}")
    return value


def _sub(value: Any, path: str, allowed: Sequence[str]) -> Mapping[str, Any]:
    block = _mapping(value, path)
    _known(block, allowed, path)
    return block


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _param(key: str, value: Any) -> Param:
    where = f"search.{key}"
    block = _mapping(value, where)
    if "choices" in block:
        _known(block, ("choices",), where)
        choices = block["choices"]
        if not isinstance(choices, list) or not choices:
            raise ConfigError(f"{where}.choices: expected a non-empty list, got {choices!r}")
        if not all(c is None or isinstance(c, (bool, int, float, str)) for c in choices):
            raise ConfigError(f"{where}.choices: each choice must be a number, string, boolean or null")
        return Param(key, "categorical", choices=tuple(choices))
    _known(block, _FLOAT_KEYS, where)
    kind = _choice(block.get("type", "float"), ("float", "int"), f"{where}.type")
    ends = {}
    for end in ("low", "high"):
        if end not in block:
            raise ConfigError(f"{where}.{end}: missing; give low and high, or choices")
        if not _is_number(block[end]):
            raise ConfigError(f"{where}.{end}: expected a number, got {block[end]!r}")
        ends[end] = integer(block[end], f"{where}.{end}", -(2**62)) if kind == "int" else float(block[end])
    low, high = ends["low"], ends["high"]
    if not low < high:
        raise ConfigError(f"{where}: low ({low:g}) must be below high ({high:g})")
    log = block.get("log", False)
    if not isinstance(log, bool):
        raise ConfigError(f"{where}.log: expected true or false, got {log!r}")
    if log and low <= 0:
        raise ConfigError(f"{where}.log: needs low > 0, got {low:g}")
    step = block.get("step")
    if step is not None:
        if not (_is_number(step) and step > 0):
            raise ConfigError(f"{where}.step: expected a positive number, got {step!r}")
        if log:
            raise ConfigError(f"{where}.step: not with log: true")
        step = integer(step, f"{where}.step", 1) if kind == "int" else float(step)
    return Param(key, kind, low, high, log, step)


def _choice(value: Any, allowed: Sequence[str], path: str) -> str:
    if value not in allowed:
        raise ConfigError(f"{path}: {value!r} is not one of {', '.join(allowed)}")
    return value


def _seeds(value: Any, path: str) -> tuple[int, ...]:
    if isinstance(value, Mapping):
        _known(value, ("range",), path)
        bounds = value.get("range")
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise ConfigError(f"{path}.range: expected [start, stop], got {bounds!r}")
        start, stop = (integer(b, f"{path}.range", 0) for b in bounds)
        return tuple(range(start, stop))
    if not isinstance(value, list):
        raise ConfigError(f"{path}: expected a list of seeds or {{range: [start, stop]}}, got {value!r}")
    seeds = tuple(integer(s, f"{path}[{i}]", 0) for i, s in enumerate(value))
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"{path}: a seed is listed twice")
    return seeds


def _objectives(value: Any) -> tuple[str, ...]:
    if value is None:
        return tuple(OBJECTIVES)
    if not isinstance(value, list) or not value or len(set(value)) != len(value):
        raise ConfigError(f"objectives: expected a list of distinct names from {', '.join(OBJECTIVES)}")
    for name in value:
        _choice(name, tuple(OBJECTIVES), "objectives")
    return tuple(value)


def _budget(value: Any) -> int:
    block = _sub(value, "budget", ("trials",))
    return integer(block.get("trials", 40), "budget.trials", 1)


def _rate(value: Any, path: str) -> float:
    if not (_is_number(value) and 0.0 <= value <= 1.0):
        raise ConfigError(f"{path}: expected a rate in [0, 1], got {value!r}")
    return float(value)


def _prune(value: Any) -> dict[str, Any]:
    block = _sub(value, "prune", ("rung", "min_rate"))
    return {
        "rung": integer(block.get("rung", 5), "prune.rung", 0),
        "min_rate": _rate(block.get("min_rate", 0.5), "prune.min_rate"),
    }


def _check_loads(spec: TuneSpec) -> None:
    """The base with the fixed keys, and with each end of every range, resolves (no run)."""
    seed = spec.train[0]
    try:
        load_scenario(spec.base, overrides=list(spec.overrides({}, seed).items()))
    except ConfigError as exc:
        raise ConfigError(f"base: {exc}") from None
    for param in spec.params:
        for value in param.extremes():
            try:
                load_scenario(spec.base, overrides=list(spec.overrides({param.key: value}, seed).items()))
            except ConfigError as exc:
                raise ConfigError(f"search.{param.key}: {value!r} does not load: {exc}") from None
