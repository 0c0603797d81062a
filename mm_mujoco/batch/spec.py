"""What a batch is: the parsed batch file (:class:`BatchSpec`), its expanded runs (:class:`Task`)
and the record each run leaves (:class:`BatchRow`). The file format is :mod:`mm_mujoco.batch.runner`'s
module doc; this module parses and checks it, and builds no scenario until :func:`validate`.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mm_mujoco.api import BACKENDS
from mm_mujoco.config.bounds import grid_size, range_length
from mm_mujoco.config.load import find_config, load_scenario, load_yaml
from mm_mujoco.errors import ConfigError, UnknownKeyError
from mm_mujoco.lbcs.potentials import FAMILIES
from mm_mujoco.outcomes import Outcome
from mm_mujoco.sim.platforms import get_platform, platform_names

BATCH_KEYS = ("base", "sweep", "zip", "run")
RUN_KEYS = ("backend", "platform", "video", "wall_limit_s", "figures")
PLATFORMS = platform_names()
MINIMA_FIELDS = tuple(f"min_{f}" for f in FAMILIES)
RESULT_FIELDS = ("outcome", "t_final", "final_distance", *MINIMA_FIELDS, "wall_time_s", "error")


# ---------------------------------------------------------------------------------------------
# the batch file
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunOptions:
    """The ``run:`` block: how every run of the batch is executed."""

    backend: str = "ode"
    platform: str | None = None
    video: dict[str, Any] | None = None
    wall_limit_s: float | None = None
    figures: bool = False


@dataclass(frozen=True)
class Axis:
    """One grid axis: a sweep key, or a zip group of keys whose values move together.

    ``values[i]`` holds one value per key of ``keys`` for grid step i.
    """

    keys: tuple[str, ...]
    values: tuple[tuple[Any, ...], ...]


@dataclass(frozen=True)
class BatchSpec:
    """A parsed batch file: the base scenario mapping, the grid axes and the run options."""

    source: str
    base: dict[str, Any]
    axes: tuple[Axis, ...]
    options: RunOptions
    raw: dict[str, Any]

    @property
    def keys(self) -> tuple[str, ...]:
        """Every swept key, in grid order."""
        return tuple(k for axis in self.axes for k in axis.keys)


@dataclass(frozen=True)
class Task:
    """One run of a batch, as sent to a worker (picklable)."""

    run_id: str
    values: dict[str, Any]
    base: dict[str, Any]
    options: RunOptions
    runs_dir: str

    @property
    def overrides(self) -> list[tuple[str, Any]]:
        return list(self.values.items())


def load_batch(source: str | Path | Mapping[str, Any], base_dir: str | Path | None = None) -> BatchSpec:
    """Read and check a batch file (or mapping) without building any scenario.

    Args:
        source: the batch YAML path, or an already-parsed mapping.
        base_dir: where a relative ``base:`` path starts for a mapping (default: the current
            folder); for a file it is the file's folder (symlinks resolved).

    Raises:
        ConfigError: one line naming the key (``sweep.gains.delta``, ``zip[0]``, ``run.backend``).
    """
    if isinstance(source, Mapping):
        raw, where, folder = copy.deepcopy(dict(source)), "<mapping>", Path(base_dir or ".")
    else:
        path = find_config(source)  # a bundled batch by name too (batch/ci_small)
        raw, where, folder = load_yaml(path), str(path), path.resolve().parent
    _check_known(raw, BATCH_KEYS, "")
    if "base" not in raw:
        raise ConfigError("base: missing; give a scenario file or an inline scenario mapping")
    base = read_base(raw["base"], folder)
    axes = _read_axes(raw.get("sweep"), raw.get("zip"))
    options = _read_options(raw.get("run"))
    return BatchSpec(source=where, base=base, axes=axes, options=options, raw=raw)


def _check_known(block: Mapping[str, Any], allowed: Sequence[str], path: str) -> None:
    for key in block:
        if key not in allowed:
            where = f"{path}.{key}" if path else str(key)
            raise UnknownKeyError(f"{where}: unknown key; allowed here: {', '.join(allowed)}")


def read_base(value: Any, folder: Path) -> dict[str, Any]:
    """A spec's ``base:``: a scenario mapping (copied) or a YAML file relative to the spec's folder."""
    if isinstance(value, Mapping):
        return copy.deepcopy(dict(value))
    if isinstance(value, str):
        path = Path(value) if Path(value).is_absolute() else folder / value
        if not path.is_file():
            raise ConfigError(f"base: no scenario file {value!r} (looked for {path})")
        return load_yaml(path)
    raise ConfigError(f"base: expected a scenario file path or mapping, got {value!r}")


def _read_axes(sweep: Any, zipped: Any) -> tuple[Axis, ...]:
    if not isinstance(sweep, Mapping) or not sweep:
        raise ConfigError("sweep: empty; give at least one key: [values] or key: {range: [start, stop]}")
    lists = {str(key): _sweep_values(str(key), values) for key, values in sweep.items()}
    groups = _read_zip(zipped, lists)
    grouped = {key: group for group in groups for key in group}
    axes, seen = [], set()
    for key in lists:
        group = grouped.get(key, (key,))
        if group in seen:
            continue
        seen.add(group)
        axes.append(Axis(group, tuple(zip(*(lists[k] for k in group), strict=True))))
    grid_size(len(axis.values) for axis in axes)  # before any scenario is built or validated
    return tuple(axes)


def _sweep_values(key: str, values: Any) -> list[Any]:
    where = f"sweep.{key}"
    if isinstance(values, Mapping) and set(values) == {"range"}:
        values = _expand_range(values["range"], where)
    if not isinstance(values, list):
        raise ConfigError(f"{where}: expected a list of values or {{range: [start, stop]}}, got {values!r}")
    if not values:
        raise ConfigError(f"{where}: empty list of values")
    return values


def _expand_range(spec: Any, where: str) -> list[int]:
    ok = isinstance(spec, list) and len(spec) in (2, 3)
    ok = ok and all(isinstance(v, int) and not isinstance(v, bool) for v in spec)
    if not ok or (len(spec) == 3 and spec[2] == 0):
        raise ConfigError(
            f"{where}.range: expected [start, stop] or [start, stop, step] integers, got {spec!r}"
        )
    range_length(spec, f"{where}.range")  # before building the list: [0, 10**12] is refused here
    return list(range(*spec))


def _read_zip(zipped: Any, lists: Mapping[str, list[Any]]) -> list[tuple[str, ...]]:
    if zipped is None:
        return []
    if not isinstance(zipped, list):
        raise ConfigError(f"zip: expected a list of key groups like [[a, b]], got {zipped!r}")
    groups: list[tuple[str, ...]] = []
    used: set[str] = set()
    for i, group in enumerate(zipped):
        if not isinstance(group, list) or len(group) < 2 or not all(isinstance(k, str) for k in group):
            raise ConfigError(f"zip[{i}]: expected a list of at least two sweep keys, got {group!r}")
        for key in group:
            if key not in lists:
                raise ConfigError(f"zip[{i}]: {key!r} is not a sweep key; sweep keys: {', '.join(lists)}")
            if key in used:
                raise ConfigError(f"zip[{i}]: {key!r} is already in another zip group")
            used.add(key)
        lengths = {key: len(lists[key]) for key in group}
        if len(set(lengths.values())) > 1:
            shown = ", ".join(f"{k} has {n}" for k, n in lengths.items())
            raise ConfigError(f"zip[{i}]: the zipped lists differ in length: {shown}")
        groups.append(tuple(group))
    return groups


def _read_options(block: Any) -> RunOptions:
    if block is None:
        return RunOptions()
    if not isinstance(block, Mapping):
        raise ConfigError(f"run: expected a mapping of {', '.join(RUN_KEYS)}, got {block!r}")
    _check_known(block, RUN_KEYS, "run")
    backend = block.get("backend", "ode")
    if backend not in BACKENDS:
        raise ConfigError(f"run.backend: {backend!r} is not one of {', '.join(BACKENDS.names())}")
    platform = block.get("platform")
    if platform is not None:
        get_platform(platform, "run.platform")
    video = block.get("video")
    video = {} if video is True else (None if video in (None, False) else video)
    if video is not None and not isinstance(video, Mapping):
        raise ConfigError(f"run.video: expected true, false or a mapping of render options, got {video!r}")
    if video is not None and backend != "mujoco":
        raise ConfigError("run.video: needs run.backend: mujoco")
    limit = block.get("wall_limit_s")
    bad_limit = isinstance(limit, bool) or not isinstance(limit, (int, float)) or not 0 < limit < math.inf
    if limit is not None and bad_limit:
        raise ConfigError(f"run.wall_limit_s: expected a number of seconds > 0, got {limit!r}")
    figures = block.get("figures", False)
    if not isinstance(figures, bool):
        raise ConfigError(f"run.figures: expected true or false, got {figures!r}")
    return RunOptions(
        backend=backend,
        platform=platform,
        video=None if video is None else dict(video),
        wall_limit_s=None if limit is None else float(limit),
        figures=figures,
    )


# ---------------------------------------------------------------------------------------------
# expansion and validation
# ---------------------------------------------------------------------------------------------


def expand(spec: BatchSpec, runs_dir: str | Path = "runs") -> list[Task]:
    """The grid of runs: the product of the axes in order (the last axis varies fastest)."""
    steps = list(itertools.product(*(axis.values for axis in spec.axes)))
    width = max(4, len(str(len(steps) - 1)))
    tasks = []
    for index, combo in enumerate(steps):
        values = {
            k: v
            for axis, step in zip(spec.axes, combo, strict=True)
            for k, v in zip(axis.keys, step, strict=True)
        }
        tasks.append(Task(f"run-{index:0{width}d}", values, spec.base, spec.options, str(runs_dir)))
    return tasks


def validate(spec: BatchSpec, tasks: Sequence[Task]) -> None:
    """Build every expanded scenario once; the first failure names its sweep axis and value.

    Raises:
        ConfigError (the class load_scenario raised) naming ``sweep.<key>`` and the value.
    """
    for task in tasks:
        try:
            load_scenario(task.base, overrides=task.overrides)
        except ConfigError as exc:
            raise type(exc)(_blame(spec, task, exc)) from None


def _blame(spec: BatchSpec, task: Task, exc: ConfigError) -> str:
    """The axis whose value fails on its own over the base, else the whole combination."""
    for axis in spec.axes:
        step = tuple(task.values[k] for k in axis.keys)
        try:
            load_scenario(task.base, overrides=list(zip(axis.keys, step, strict=True)))
        except ConfigError as alone:
            if len(step) == 1:
                return f"sweep.{axis.keys[0]}: value {step[0]!r}: {alone}"
            shown = ", ".join(f"{k}={v!r}" for k, v in zip(axis.keys, step, strict=True))
            return f"sweep (zip {', '.join(axis.keys)}): values {shown}: {alone}"
    shown = ", ".join(f"{k}={v!r}" for k, v in task.values.items())
    return f"sweep: {task.run_id} ({shown}): {exc}"


def spec_hash(spec: BatchSpec) -> str:
    """A digest of what the runs depend on (base, grid, backend, platform, video, figures)."""
    options = asdict(spec.options)
    options.pop("wall_limit_s")  # raising the limit on resume is allowed
    payload = {
        "base": spec.base,
        "axes": [[list(a.keys), list(a.values)] for a in spec.axes],
        "options": options,
    }
    text = json.dumps(payload, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------------
# the record of one run
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BatchRow:
    """One line of ``results.jsonl``: the run, its swept values and what it ended with.

    ``t_final``, ``final_distance`` and ``minima`` are None for a run that finished no
    simulation (``error``, ``timeout_wall``; ``error`` holds the one-line reason).
    """

    run_id: str
    values: Mapping[str, Any]
    outcome: str
    t_final: float | None = None
    final_distance: float | None = None
    minima: Mapping[str, float | None] = field(default_factory=dict)  # family -> min over the run
    wall_time_s: float = 0.0
    error: str = ""

    @property
    def reached(self) -> bool:
        return self.outcome == Outcome.REACHED

    def to_json(self) -> dict[str, Any]:
        """The flat mapping written to results.jsonl and batch_row.json (swept keys inline)."""
        return {
            "run_id": self.run_id,
            **self.values,
            "outcome": str(self.outcome),
            "t_final": self.t_final,
            "final_distance": self.final_distance,
            **{f"min_{f}": self.minima.get(f) for f in FAMILIES},
            "wall_time_s": self.wall_time_s,
            "error": self.error,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> BatchRow:
        """Read a flat mapping back (every key that is not a result field is a swept value)."""
        fixed = {"run_id", *RESULT_FIELDS}
        return cls(
            run_id=data["run_id"],
            values={k: v for k, v in data.items() if k not in fixed},
            outcome=data["outcome"],
            t_final=data.get("t_final"),
            final_distance=data.get("final_distance"),
            minima={f: data.get(f"min_{f}") for f in FAMILIES},
            wall_time_s=data.get("wall_time_s", 0.0),
            error=data.get("error", ""),
        )


def as_row(row: BatchRow | Mapping[str, Any]) -> BatchRow:
    """A BatchRow from a row or its JSON mapping (rows read back from results.jsonl)."""
    return row if isinstance(row, BatchRow) else BatchRow.from_json(row)
