"""The Table II random obstacle generator (paper Sec. V, intervals read as in paper-notes).

Ellipse centres in [3, η−3]², semi-axes in (0, 3], ψ ∈ [−π, π], γ ∈ [1, 5] per (body, obstacle);
rod starts in [4, η−4]², ends within ±4 of the start per axis, σ ∈ (0, 1] per (body, obstacle).
An obstacle that would cover an initial body (inflated by its radius plus ``margin``) or the target
(kept clear for link n in any pose) is rejected and redrawn, at most ``max_attempts`` times.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from mm_mujoco.config.bounds import (
    MAX_OBSTACLE_SPEED,
    MAX_OBSTACLES,
    MAX_PLACEMENT_ATTEMPTS,
    MAX_RANDOM_OBSTACLES,
    at_most,
    integer,
    is_number,
    show,
)
from mm_mujoco.errors import ConfigError, PlacementError
from mm_mujoco.lbcs.kinematics import body_centres
from mm_mujoco.scenario import Motion, Scenario

DEFAULTS = {"seed": 0, "ellipses": 20, "rods": 20, "margin": 0.5, "max_attempts": 1000}
# obstacles.random.moving draws from its own stream, so a layout's obstacles are the same with or
# without it: np.random.default_rng([seed, MOTION_STREAM])
MOTION_STREAM = 1


def _clearances(base: Scenario, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Points to keep clear and the radius around each: initial bodies, and the target."""
    n = base.n
    centres = body_centres(base.initial_state[: n + 3].copy(), base.lengths)
    radii = base.radii + margin
    target_radius = base.target_radius + base.links[-1] / 2 + base.radii[-1] + margin
    points = np.vstack([centres, base.target_center[None, :]])
    return points, np.concatenate([radii, [target_radius]])


def _ellipse_clear(points, radii, center, axes, angle) -> bool:
    c, s = math.cos(angle), math.sin(angle)
    d = points - center
    du = (d[:, 0] * c + d[:, 1] * s) / (axes[0] + radii)
    dv = (-d[:, 0] * s + d[:, 1] * c) / (axes[1] + radii)
    with np.errstate(over="ignore"):  # in a huge workspace a far point squares to inf: clear, as it is
        return bool(np.all(du * du + dv * dv > 1.0))


def _rod_clear(points, radii, start, end) -> bool:
    seg = end - start
    lam = np.clip(((points - start) @ seg) / (seg @ seg), 0.0, 1.0)
    closest = start + lam[:, None] * seg
    with np.errstate(over="ignore"):  # as in _ellipse_clear
        return bool(np.all(np.linalg.norm(points - closest, axis=1) > radii))


def _read_block(block: Mapping[str, Any], path: str) -> dict[str, Any]:
    if not isinstance(block, Mapping):
        raise ConfigError(f"{path}: expected a mapping like {{seed: 0, ellipses: 20, rods: 20}}")
    out = dict(DEFAULTS, **block)
    out.pop("moving", None)  # draw_motions' (:func:`_read_moving`)
    out["seed"] = integer(out["seed"], f"{path}.seed")
    out["max_attempts"] = integer(out["max_attempts"], f"{path}.max_attempts", minimum=1)
    for key in ("ellipses", "rods"):
        out[key] = integer(out[key], f"{path}.{key}", maximum=MAX_RANDOM_OBSTACLES)
    margin = out["margin"]
    if not is_number(margin) or not 0 <= margin < 1e308:
        raise ConfigError(f"{path}.margin: expected a number >= 0, got {show(margin)}")
    return out


class _Budget:
    """Placement attempts left for the whole layout (:data:`MAX_PLACEMENT_ATTEMPTS`)."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.left = MAX_PLACEMENT_ATTEMPTS

    def place(self, kind: str, index: int, draw: Callable[[], tuple | None], attempts: int) -> tuple:
        """The first clear draw of ``draw()`` within ``attempts`` tries and the layout's budget."""
        for _ in range(min(attempts, self.left)):
            self.left -= 1
            found = draw()
            if found is not None:
                return found
        if self.left == 0:
            raise PlacementError(
                f"{self.path}: gave up at {kind} {index}: the layout used all "
                f"{MAX_PLACEMENT_ATTEMPTS} placement attempts (fewer obstacles, or a smaller margin)"
            )
        raise PlacementError(
            f"{self.path}: could not place {kind} {index} clear of the robot and target "
            f"in {attempts} attempts"
        )


def draw_layout(block: Mapping[str, Any], base: Scenario, path: str = "obstacles.random"):
    """Draw Table II obstacles with ``np.random.default_rng(seed)``.

    Returns:
        (seed, [centres (q,2), axes (q,2), angles (q,), gamma (q, n+1)],
         [starts (z,2), ends (z,2), sigma (z, n+1)])
    """
    spec = _read_block(block, path)
    for key, given in (("ellipses", len(base.ellipse_center)), ("rods", len(base.rod_start))):
        what = f"{key} with the {given} of obstacles.{key}"
        at_most(given + spec[key], MAX_OBSTACLES, f"{path}.{key}", what)
    rng = np.random.default_rng(spec["seed"])
    eta = base.workspace
    bodies = base.n + 1
    points, radii = _clearances(base, float(spec["margin"]))
    if np.any(eta <= 8.0):
        raise PlacementError(f"{path}: the workspace must exceed 8 m per side for Table II obstacles")
    budget = _Budget(path)

    def ellipse() -> tuple | None:
        center = rng.uniform([3.0, 3.0], eta - 3.0)
        axes = 3.0 - rng.uniform(0.0, 3.0, size=2)  # (0, 3]: a zero axis is degenerate
        angle = rng.uniform(-math.pi, math.pi)
        gamma = rng.uniform(1.0, 5.0, size=bodies)
        return (center, axes, angle, gamma) if _ellipse_clear(points, radii, center, axes, angle) else None

    def rod() -> tuple | None:
        start = rng.uniform([4.0, 4.0], eta - 4.0)
        end = start + rng.uniform(-4.0, 4.0, size=2)
        sigma = 1.0 - rng.uniform(0.0, 1.0, size=bodies)  # (0, 1]: σ must be > 0
        clear = np.hypot(*(end - start)) > 1e-6 and _rod_clear(points, radii, start, end)
        return (start, end, sigma) if clear else None

    ellipses = [budget.place("ellipse", i, ellipse, spec["max_attempts"]) for i in range(spec["ellipses"])]
    rods = [budget.place("rod", i, rod, spec["max_attempts"]) for i in range(spec["rods"])]
    ell = [
        np.array([e[0] for e in ellipses]).reshape(-1, 2),
        np.array([e[1] for e in ellipses]).reshape(-1, 2),
        np.array([e[2] for e in ellipses]).reshape(-1),
        np.array([e[3] for e in ellipses]).reshape(-1, bodies),
    ]
    rod_arrays = [
        np.array([r[0] for r in rods]).reshape(-1, 2),
        np.array([r[1] for r in rods]).reshape(-1, 2),
        np.array([r[2] for r in rods]).reshape(-1, bodies),
    ]
    return int(spec["seed"]), ell, rod_arrays


def _fraction_speeds(value: Any, path: str) -> tuple[float, float, float]:
    """``moving: {fraction, speed: [min, max]}``: fraction in [0, 1], 0 <= min <= max [m/s]."""
    if not isinstance(value, Mapping) or "fraction" not in value or "speed" not in value:
        raise ConfigError(f"{path}: expected a mapping like {{fraction: 0.25, speed: [0.1, 0.3]}}")
    fraction = value["fraction"]
    if isinstance(fraction, bool) or not isinstance(fraction, (int, float)) or not 0 <= fraction <= 1:
        raise ConfigError(f"{path}.fraction: expected a number in [0, 1], got {fraction!r}")
    speed = value["speed"]
    ok = isinstance(speed, list) and len(speed) == 2
    ok = ok and all(not isinstance(v, bool) and isinstance(v, (int, float)) for v in speed)
    if not ok or not 0 <= speed[0] <= speed[1] <= MAX_OBSTACLE_SPEED:
        raise ConfigError(
            f"{path}.speed: expected [min, max] [m/s] with 0 <= min <= max <= {MAX_OBSTACLE_SPEED:g}, got {speed!r}"  # noqa: E501
        )
    return float(fraction), float(speed[0]), float(speed[1])


def draw_motions(block: Mapping[str, Any], ellipses: int, rods: int, path: str = "obstacles.random"):
    """Motions of the drawn obstacles under ``moving:`` (absent: all fixed, ``([], [])`` extended
    by None). round(fraction × count) of them, chosen at random, move straight at a speed drawn in
    [min, max] in a uniform direction, reflecting at the walls (one drawn at speed 0 stays fixed:
    ``speed: [0, 0]`` is the fixed layout itself). Drawn from
    ``default_rng([seed, MOTION_STREAM])``, after the layout, so the layout is unchanged."""
    moving = block.get("moving")
    fixed: tuple[list, list] = ([None] * ellipses, [None] * rods)
    if moving is None:
        return fixed
    fraction, low, high = _fraction_speeds(moving, f"{path}.moving")
    seed = integer(block.get("seed", DEFAULTS["seed"]), f"{path}.seed")
    rng = np.random.default_rng([seed, MOTION_STREAM])
    total = ellipses + rods
    chosen: Any = np.sort(rng.choice(total, size=round(fraction * total), replace=False)) if total else []
    motions: list[Motion | None] = [None] * total
    for i in chosen:
        speed = rng.uniform(low, high)
        heading = rng.uniform(-math.pi, math.pi)
        velocity = (speed * math.cos(heading), speed * math.sin(heading))
        if speed > 0.0:  # one drawn at rest stands still: planned around, the layout's fixed twin
            motions[int(i)] = Motion(type="linear", velocity=velocity)
    return motions[:ellipses], motions[ellipses:]
