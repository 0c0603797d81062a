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
# Obstacles per kind, explicit and random together: Table II uses 20; a run's cost grows linearly
# with the count (40 obstacles: ~25 s for the paper run), so 1000 per kind is already a ~10-minute run.
MAX_OBSTACLES = 1000
MAX_RANDOM_OBSTACLES = MAX_OBSTACLES
# Links: the bundled robots have 3 to 5. A simulated second of a 100-link chain among 40 obstacles
# takes ~3 s in the ODE (20 links: 0.5 s), and its workspace must exceed 2Σr_m (~100 m).
MAX_LINKS = 100
# Samples one run records (sim.t_max / sim.output_dt): the bundled configs record at most 75 000
# (1500 s every 0.02 s). A sample costs ~0.4 kB (ODE) to ~1.1 kB (wheeled MuJoCo) at the run's peak
# memory, so 5e6 samples (1e5 s every 0.02 s) is 2-5 GB, reached only by a run that lasts that long
# (the MuJoCo recording grows as it records).
MAX_SAMPLES = 5_000_000
# Worker processes of a batch or a render: each is a spawned Python with numba and MuJoCo loaded
# (~0.3 GB); more than 256 would exhaust memory before they helped.
MAX_WORKERS = 256
# Physics steps of one MuJoCo run (sim.t_max / mujoco.timestep): the bundled configs take at most
# 7.5e5 (1500 s at 2 ms); a closed-loop step costs tens of µs (300 µs measured on a loaded 2-core
# machine), so 1e10 steps is days of CPU; the counts stay exact in int64 and in the times k·h.
MAX_PHYSICS_STEPS = 10**10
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
        raise ConfigError(f"{path}: expected an integer, got {show(value)}")
    if value < minimum:
        raise ConfigError(f"{path}: must be >= {minimum}, got {magnitude(value)}")
    if value > maximum:
        raise ConfigError(f"{path}: must be <= {maximum}, got {magnitude(value)}")
    return int(value)


def magnitude(value: float) -> str:
    """A number for a message: ``%g``, or the order of magnitude of an integer too large for a
    float (a YAML integer may have thousands of digits)."""
    try:
        return f"{value:g}"
    except OverflowError:
        return f"{'-' if value < 0 else ''}~1e{int(abs(value).bit_length() * math.log10(2))} (an integer)"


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


def at_most(count: int, limit: int, path: str, what: str) -> int:
    """``count`` items of a list at ``path`` (``what``: its items, plural), refused past ``limit``
    (before the items are read)."""
    if count > limit:
        raise ConfigError(f"{path}: {count} {what}; a scenario has at most {limit}")
    return count


def workers(value: Any, path: str = "workers") -> int:
    """A number of worker processes: a whole number in 1..:data:`MAX_WORKERS` (NumPy's too)."""
    if not (is_number(value) and isinstance(value, numbers.Integral)) or not 1 <= value <= MAX_WORKERS:
        raise ConfigError(f"{path}: {value!r} is not a whole number of processes in 1..{MAX_WORKERS}")
    return int(value)


def run_length(t_max: float, output_dt: float, timestep: float) -> tuple[float, float]:
    """(samples, physics steps) of a run to ``sim.t_max``, refused past :data:`MAX_SAMPLES` or
    :data:`MAX_PHYSICS_STEPS` (floats: an overflow to inf is refused too)."""
    samples, steps = t_max / output_dt, t_max / timestep
    if not samples <= MAX_SAMPLES:
        raise ConfigError(
            f"sim.t_max: {t_max:g} s is {samples:.3g} samples of sim.output_dt = {output_dt:g} s; a run "
            f"records at most {MAX_SAMPLES} (a shorter t_max or a larger output_dt)"
        )
    if not steps <= MAX_PHYSICS_STEPS:
        raise ConfigError(
            f"sim.t_max: {t_max:g} s is {steps:.3g} physics steps of mujoco.timestep = {timestep:g} s; "
            f"a run takes at most {MAX_PHYSICS_STEPS:.0e} (a shorter t_max or a larger timestep)"
        )
    return samples, steps


def show(value: Any) -> str:
    """A value for a message: its repr, cut to 60 characters (an integer past Python's 4300-digit
    repr limit by its magnitude, a container holding one by its type)."""
    try:
        text = repr(value)
    except ValueError:
        text = magnitude(value) if isinstance(value, int) else f"a {type(value).__name__} of huge integers"
    return text if len(text) <= 60 else text[:57] + "..."


__all__ = ["MAX_INT", "MAX_LINKS", "MAX_OBSTACLES", "MAX_OBSTACLE_RATE", "MAX_OBSTACLE_SPEED",
           "MAX_PATH_WAYPOINTS", "MAX_PHYSICS_STEPS", "MAX_PLACEMENT_ATTEMPTS", "MAX_RANDOM_OBSTACLES",
           "MAX_RUNS", "MAX_SAMPLES", "MAX_WORKERS", "at_most", "grid_size", "integer", "is_number",
           "magnitude", "range_length", "run_length", "show", "workers"]  # fmt: skip
# Moving obstacles: the speed sweep goes to 1 m/s and the robot's v_max is 5 m/s; an obstacle
# faster than 20 m/s crosses the Table II workspace in 2.5 s, which no setting of the paper's
# controller escapes. Turning and circling rates likewise (10 rad/s: a turn in 0.6 s).
MAX_OBSTACLE_SPEED = 20.0  # [m/s]
MAX_OBSTACLE_RATE = 10.0  # [rad/s]
MAX_PATH_WAYPOINTS = 1000  # every kernel call walks the polyline
