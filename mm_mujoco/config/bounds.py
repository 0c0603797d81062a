"""Upper bounds on the work one input may ask for, checked before the work starts.

An input that would run for ever or exhaust memory is bad input: refused with one line that says
the bound (a :class:`~mm_mujoco.errors.ConfigError`), never an internal error or a hang.
The numbers are generous against what the bundled configs use (each says why).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

from mm_mujoco.errors import ConfigError

# Integers end up in numpy/numba int64 (seeds, step counts): a larger one cannot be represented.
MAX_INT = 2**63 - 1
# Runs in one batch: validation alone costs ~0.3 ms a run and a run 1-30 s; 10 000 runs is days of
# CPU on a 2-core machine. A larger sweep is several batches.
MAX_RUNS = 10_000
# Random obstacles per kind: Table II uses 20; a run's cost grows linearly with the count
# (40 obstacles: ~25 s for the paper run), so 1000 per kind is already a ~10-minute run.
MAX_RANDOM_OBSTACLES = 1000
# Placement attempts over a whole random layout (~20 µs each, i.e. ~4 s): the default layout
# needs ~40 and may use (20 + 20) x max_attempts = 40 000.
MAX_PLACEMENT_ATTEMPTS = 200_000


def is_number(value: Any) -> bool:
    """A real number, Python's or NumPy's (``np.int64``, ``np.float32``); never a bool or a string."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def integer(value: Any, path: str, minimum: int = 0, maximum: int = MAX_INT) -> int:
    """A whole number in [minimum, maximum], Python's or NumPy's (an integral float such as ``1e3``
    is accepted)."""
    whole = isinstance(value, numbers.Integral) or (is_number(value) and math.isfinite(value)
                                                    and float(value).is_integer())  # fmt: skip
    if not is_number(value) or not whole:
        raise ConfigError(f"{path}: expected an integer, got {_show(value)}")
    if value < minimum:
        raise ConfigError(f"{path}: must be >= {minimum}, got {value:g}")
    if value > maximum:
        raise ConfigError(f"{path}: must be <= {maximum}, got {value:g}")
    return int(value)


def grid_size(axis_lengths: Iterable[int], where: str = "sweep") -> int:
    """The number of runs of a grid, refused past :data:`MAX_RUNS` (before anything is expanded)."""
    total = math.prod(axis_lengths)
    if total > MAX_RUNS:
        raise ConfigError(
            f"{where}: {total} runs; a batch holds at most {MAX_RUNS} (split the sweep into batches)"
        )
    return total


def range_length(spec: list[int], where: str) -> int:
    """Length of ``range(*spec)`` without building it, refused past :data:`MAX_RUNS`."""
    length: float
    try:
        length = len(range(*spec))
    except OverflowError:  # more than sys.maxsize values
        length = math.inf
    if length > MAX_RUNS:
        raise ConfigError(f"{where}: {length:g} values; a batch holds at most {MAX_RUNS} runs")
    return int(length)  # finite here


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


__all__ = ["MAX_INT", "MAX_PLACEMENT_ATTEMPTS", "MAX_RANDOM_OBSTACLES", "MAX_RUNS", "grid_size",
           "integer", "is_number", "range_length", "MAX_OBSTACLE_SPEED", "MAX_OBSTACLE_RATE",
           "MAX_PATH_WAYPOINTS"]  # fmt: skip
# Moving obstacles: the speed sweep goes to 1 m/s and the robot's v_max is 5 m/s; an obstacle
# faster than 20 m/s crosses the Table II workspace in 2.5 s, which no setting of the paper's
# controller escapes. Turning and circling rates likewise (10 rad/s: a turn in 0.6 s).
MAX_OBSTACLE_SPEED = 20.0  # [m/s]
MAX_OBSTACLE_RATE = 10.0  # [rad/s]
MAX_PATH_WAYPOINTS = 1000  # every kernel call walks the polyline
