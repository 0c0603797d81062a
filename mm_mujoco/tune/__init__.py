"""Parameter optimisation (``mm-mujoco tune``): Optuna over gains and guidance, each trial a batch
over training seeds, the chosen configuration evaluated on held-out seeds.

:mod:`~mm_mujoco.tune.spec` parses the tune YAML, :mod:`~mm_mujoco.tune.objective` evaluates one
trial, :mod:`~mm_mujoco.tune.study` holds the Optuna study (storage, samplers, parallel trials),
:mod:`~mm_mujoco.tune.report` writes the outputs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mm_mujoco.config import bounds
from mm_mujoco.errors import ConfigError
from mm_mujoco.tune.spec import TuneSpec, load_tune

__all__ = ["TuneResult", "TuneSpec", "load_tune", "run_tune"]


@dataclass(frozen=True)
class TuneResult:
    """What a tune call left in its folder (``info``: tune.json's content)."""

    out_dir: Path
    finished: int
    info: dict[str, Any]


def run_tune(
    source: str | Path | Mapping[str, Any],
    out_dir: str | Path,
    *,
    trials: int | None = None,
    workers: int = 1,
    storage: str | None = None,
    executor: str = "process",
    address: str | None = None,
    heldout: bool = True,
) -> TuneResult:
    """Run (or resume) a tune into ``out_dir``: ``mm-mujoco tune TUNE.yaml --out DIR``.

    Args:
        source: the tune YAML (or a mapping, whose relative ``base`` starts at the current folder).
        out_dir: the tune folder (created; re-use it to resume the study).
        trials: finished trials the study should hold (default the spec's ``budget.trials``).
        workers: optimising processes (``process``) or Dask workers of a local cluster (``dask``).
        storage: an Optuna RDB URL (default ``sqlite:///DIR/study.db``).
        executor: ``process`` or ``dask``; ``address`` a Dask scheduler (None: a local cluster).
        heldout: evaluate the chosen and the bundled configuration on the held-out seeds.

    Raises:
        ConfigError: bad input, before any trial runs (one line naming the key or option).
    """
    from mm_mujoco.tune.report import write_outputs
    from mm_mujoco.tune.study import finished, optuna_module, run_trials, storage_url

    optuna_module()
    if executor not in ("process", "dask"):
        raise ConfigError(f"executor: {executor!r} is not one of process, dask")
    workers = bounds.workers(workers)  # 1..MAX_WORKERS, as batch and render workers
    if trials is not None and (isinstance(trials, bool) or not isinstance(trials, int) or trials < 1):
        raise ConfigError(f"trials: expected a positive integer, got {trials!r}")
    spec = load_tune(source)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    url = storage_url(out, storage)
    study = run_trials(spec, url, trials or spec.trials, workers, executor, address, out / "dask")
    info = write_outputs(out, spec, study, url, heldout, workers, executor, address)
    return TuneResult(out_dir=out, finished=finished(study), info=info)
