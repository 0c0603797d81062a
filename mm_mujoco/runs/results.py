"""A finished run in memory (:class:`Run`) and its run directory on disk.

Run directory contract (public: users script against these names):
``scenario.yaml`` (resolved), ``trajectory.npz`` (``t``, ``state``, ``u``, ``L``, ``Ldot``,
``min_W``, ``min_EO``, ``min_RO``, ``min_S``, ``min_U`` plus backend extras; ``state_names``,
``u_names`` and ``<key>_names`` name the columns of the 2-D ones; a MuJoCo run's extras and summary
keys are its :class:`~mm_mujoco.sim.recording.MujocoRecording`), ``summary.json`` (with its
``provenance``), and ``figures/``. :func:`load_run` (``mm_mujoco.load_run``) reads one back.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, cast

import numpy as np

from mm_mujoco.config.load import load_scenario, save_scenario
from mm_mujoco.errors import RunDirError
from mm_mujoco.lbcs.potentials import FAMILIES
from mm_mujoco.outcomes import RUN_OUTCOMES, Outcome, describe, final_time
from mm_mujoco.robot_models.columns import Columns, column_names
from mm_mujoco.runs.provenance import provenance
from mm_mujoco.runs.rundir import atomic_file, write_atomic
from mm_mujoco.scenario import Scenario

OUTCOMES = tuple(str(o) for o in RUN_OUTCOMES)  # the outcome names a run can record
CORE_ARRAYS = ("t", "state", "u", "L", "Ldot") + tuple(f"min_{f}" for f in FAMILIES)


class Recording(Protocol):
    """A backend's own record of a run beyond the core arrays (the MuJoCo backend's
    :class:`~mm_mujoco.sim.recording.MujocoRecording`)."""

    @property
    def platform(self) -> str: ...

    def arrays(self) -> dict[str, np.ndarray]: ...

    def to_json(self) -> dict[str, Any]: ...


#: takes a backend's recording out of a loaded run's arrays and summary (None: it has none)
RecordingReader = Callable[[dict[str, np.ndarray], dict[str, Any]], "Recording | None"]


@dataclass
class Run:
    """Arrays sampled along a run, its outcome and summary numbers.

    state is (T, 2n+5) in the paper's order; u is (T, n+2); minima is (T, 5) for W, EO, RO, S, U.
    """

    scenario: Scenario
    backend: str
    outcome: Outcome
    t: np.ndarray
    state: np.ndarray
    u: np.ndarray
    L: np.ndarray
    Ldot: np.ndarray
    minima: np.ndarray
    wall_time_s: float = 0.0  # [s] the whole simulate call: start-up, then the simulation
    message: str = ""
    recording: Recording | None = None  # the MuJoCo backend's (None for the ODE)
    # what else a run carries: the ODE solver's counts, route guidance's target and legs, videos
    extra_arrays: dict[str, np.ndarray] = field(default_factory=dict)
    extra_summary: dict[str, Any] = field(default_factory=dict)
    startup_wall_s: float = 0.0  # [s] of wall_time_s before the first step: model, numba compilation

    @property
    def simulation_wall_s(self) -> float:
        """Wall time [s] after the start-up: the steps, the callbacks, the result's assembly."""
        return max(float(self.wall_time_s) - float(self.startup_wall_s), 0.0)

    @property
    def t_end(self) -> float:
        """The last sample's time: when the run stopped."""
        return float(self.t[-1]) if self.t.size else 0.0

    @property
    def t_final(self) -> float:
        """When the run ended: its outcome's time, for a stall when it came to rest
        (:func:`~mm_mujoco.outcomes.final_time`; the samples after it stay recorded)."""
        switches = self.extra_summary.get("switch_times") or ()
        return final_time(self.outcome, self.scenario, self.t, self.state, switches)

    def described(self) -> Run:
        """This run, its message (when empty) the one-line description of how it ended."""
        if not self.message:
            last = (self.state[-1], self.minima[-1])
            self.message = describe(self.outcome, self.scenario, *last, self.t_end, self.t_final)
        return self

    @property
    def final_distance(self) -> float:
        """Distance of the last end-effector sample from the target centre [m]."""
        return float(np.hypot(*(self.state[-1, :2] - self.scenario.target_center)))

    @property
    def platform(self) -> str | None:
        """The MuJoCo platform that ran (None for the ODE)."""
        return None if self.recording is None else self.recording.platform

    def extras(self) -> dict[str, np.ndarray]:
        """Every per-sample array beyond the core ones: the recording's, then the other extras."""
        recorded = {} if self.recording is None else self.recording.arrays()
        return recorded | self.extra_arrays

    @property
    def columns(self) -> Columns:
        """Column names of ``state``, ``u`` and the named 2-D extras (:func:`column_names`)."""
        return column_names(self.scenario)

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.columns.state

    @property
    def u_names(self) -> tuple[str, ...]:
        return self.columns.u

    def arrays(self) -> dict[str, np.ndarray]:
        core = {"t": self.t, "state": self.state, "u": self.u, "L": self.L, "Ldot": self.Ldot}
        core.update({f"min_{f}": self.minima[:, i] for i, f in enumerate(FAMILIES)})
        extras = self.extras()
        return {**core, **extras, **_name_arrays(self.columns, extras)}

    def frame(self) -> dict[str, np.ndarray]:
        """Every per-sample signal as one named 1-D column of length T (pandas-free; ``pandas.DataFrame(
        run.frame())`` makes a data frame): ``t``, the state by name (``x``, ``y``, ``theta0``, …),
        ``u1``…, ``L``, ``Ldot``, ``min_W``…, then the backend extras, 2-D ones split by their names
        (``target_x``) or as ``key[i]``."""
        cols = self.columns
        table: dict[str, np.ndarray] = {"t": self.t}
        table.update(zip(cols.state, self.state.T, strict=True))
        table.update(zip(cols.u, self.u.T, strict=True))
        table.update({"L": self.L, "Ldot": self.Ldot})
        table.update({f"min_{f}": self.minima[:, i] for i, f in enumerate(FAMILIES)})
        for key, value in self.extras().items():
            if value.ndim == 1:
                table[key] = value
            else:
                flat = value.reshape(value.shape[0], -1)
                names = cols.extras.get(key) or [f"{key}[{i}]" for i in range(flat.shape[1])]
                table.update(zip(names, flat.T, strict=True))
        return table

    def summary(self) -> dict[str, Any]:
        min_avoid = {f: finite_or_none(np.min(self.minima[:, i])) for i, f in enumerate(FAMILIES)}
        out: dict[str, Any] = {
            "backend": self.backend,
            "outcome": str(self.outcome),
            "message": self.message,
            "t_final": self.t_final,
            "t_end": self.t_end,
            "final_distance": self.final_distance,
            "min_avoidance": min_avoid,
            "wall_time_s": float(self.wall_time_s),
            "startup_wall_s": float(self.startup_wall_s),
            "simulation_wall_s": self.simulation_wall_s,
            "n_links": self.scenario.n,
            "samples": int(self.t.size),
            "random_seed": self.scenario.random_seed,
        }
        if self.recording is not None:
            out.update(self.recording.to_json())
        out.update(self.extra_summary)
        return out


def _name_arrays(cols: Columns, extras: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``state_names``, ``u_names`` and ``<key>_names`` for the named extras, as string arrays."""
    named = {"state": cols.state, "u": cols.u}
    named.update({key: cols.extras[key] for key in extras if key in cols.extras})
    return {f"{key}_names": np.array(names, dtype=str) for key, names in named.items()}


def finite_or_none(value: Any) -> float | None:
    """A JSON-safe float: None for None, NaN and ±inf (the one NaN→null rule of every output)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def jsonable(value: Any) -> Any:
    """Plain JSON values: numpy scalars and arrays unwrapped, NaN and ±inf as null."""
    if isinstance(value, dict):
        return {key: jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(item) for item in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return finite_or_none(value)
    return value


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically (:func:`~mm_mujoco.runs.rundir.write_atomic`), NaN and ±inf as null."""
    write_atomic(path, json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n")


def prepare_run_dir(out_dir: str | Path, scenario: Scenario) -> Path:
    """Create the directory and write the resolved ``scenario.yaml`` before any work."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_scenario(scenario, out / "scenario.yaml")
    return out


def write_run(run: Run, out_dir: str | Path, figures: bool = False) -> Path:
    """Write trajectory.npz and summary.json into a prepared run directory.

    The store draws no figures (:func:`mm_mujoco.api.execute` calls :mod:`mm_mujoco.report.plots` after
    writing the run); ``figures`` stays only so that older callers' ``figures=False`` still works.
    """
    if figures:
        raise ValueError("figures: write_run draws none; call mm_mujoco.report.plots.run_figures")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not (out / "scenario.yaml").exists():
        save_scenario(run.scenario, out / "scenario.yaml")
    with atomic_file(out / "trajectory.npz") as tmp:
        np.savez_compressed(tmp, **cast("dict[str, Any]", run.arrays()))  # the stub types **kwds as bool
    write_json(out / "summary.json", {**run.summary(), "provenance": provenance()})
    return out


def load_run(run_dir: str | Path, read_recording: RecordingReader | None = None) -> Run:
    """Read a run directory back into a :class:`Run` (scenario, arrays, summary).

    ``read_recording`` takes the backend's own recording out of the arrays and summary (the MuJoCo
    backend's :meth:`~mm_mujoco.sim.recording.MujocoRecording.from_saved`); without it they stay in
    ``extra_arrays``/``extra_summary``. :func:`mm_mujoco.api.load_run` picks it by the run's backend.

    Raises:
        ConfigError: ``scenario.yaml`` is missing or invalid.
        RunDirError: ``summary.json`` or ``trajectory.npz`` is missing, truncated or torn (named).
    """
    run_dir = Path(run_dir)
    scenario = load_scenario(run_dir / "scenario.yaml")
    summary = _read_summary(run_dir / "summary.json")
    arrays = _read_arrays(run_dir / "trajectory.npz")
    minima = np.stack([arrays.pop(f"min_{f}") for f in FAMILIES], axis=1)
    core = {k: arrays.pop(k) for k in ("t", "state", "u", "L", "Ldot")}
    known = {"backend", "outcome", "message", "t_final", "t_end", "final_distance", "min_avoidance",
             "wall_time_s", "startup_wall_s", "simulation_wall_s", "n_links", "samples", "random_seed",
             "provenance"}  # fmt: skip
    rest = {k: v for k, v in summary.items() if k not in known}
    recording = None if read_recording is None else read_recording(arrays, rest)
    return Run(
        scenario=scenario, backend=summary["backend"], outcome=Outcome(summary["outcome"]), minima=minima,
        wall_time_s=summary.get("wall_time_s", 0.0), message=summary.get("message", ""),
        startup_wall_s=summary.get("startup_wall_s", 0.0),
        recording=recording, extra_arrays=arrays, extra_summary=rest,
        **core,
    )  # fmt: skip


def _damaged(path: Path, why: str) -> RunDirError:
    return RunDirError(f"{path}: damaged ({why}); the run folder cannot be read, run it again")


def _read_summary(path: Path) -> dict[str, Any]:
    """summary.json as a mapping with a run's backend and outcome."""
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunDirError(f"{path}: missing; not a complete run folder") from None
    except OSError as exc:
        raise RunDirError(f"{path}: cannot read it ({exc.strerror})") from None
    except ValueError as exc:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise _damaged(path, f"not JSON: {exc}") from None
    if not isinstance(summary, dict):
        raise _damaged(path, "not a JSON object")
    if summary.get("backend") not in ("ode", "mujoco") or summary.get("outcome") not in OUTCOMES:
        raise _damaged(path, "no backend and outcome of a run")
    return summary


def _read_arrays(path: Path) -> dict[str, np.ndarray]:
    """trajectory.npz's arrays (the ``*_names`` columns left out), every core array present."""
    import zipfile
    import zlib

    try:
        with np.load(path) as data:
            return _core_present(path, {k: data[k] for k in data.files if not k.endswith("_names")})
    except FileNotFoundError:
        raise RunDirError(f"{path}: missing; not a complete run folder") from None
    except (zipfile.BadZipFile, zlib.error, EOFError, ValueError, KeyError) as exc:
        raise _damaged(path, f"not a complete .npz archive: {exc}") from None
    except OSError as exc:
        raise RunDirError(f"{path}: cannot read it ({exc.strerror or exc})") from None


def _core_present(path: Path, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    missing = [name for name in CORE_ARRAYS if name not in arrays]
    if missing:
        raise _damaged(path, f"no {', '.join(missing)}")
    return arrays
