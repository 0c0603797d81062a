"""Scenario configs: YAML loading, schema validation, the Table II random generator, resolution.

Every error is a :class:`~mm_mujoco.errors.ConfigError` whose one-line message names the YAML
path (``obstacles.ellipses[2].axes``), the value and what is allowed. Unknown keys are rejected
with the close match suggested. Validation happens entirely here, before any run starts.
"""

from __future__ import annotations

import copy
import difflib
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from mm_mujoco.config import yaml_io
from mm_mujoco.config.bounds import (
    MAX_LINKS,
    MAX_OBSTACLE_RATE,
    MAX_OBSTACLE_SPEED,
    MAX_OBSTACLES,
    MAX_PATH_WAYPOINTS,
    at_most,
    integer,
    is_number,
    magnitude,
    run_length,
    show,
)
from mm_mujoco.config.random_layout import DEFAULTS as RANDOM_DEFAULTS
from mm_mujoco.errors import ConfigError, PlacementError, UnknownKeyError
from mm_mujoco.lbcs.potentials import FAMILIES, body_name
from mm_mujoco.robot_models import (
    RobotModel,
    check_initial_domain,
    domain_violations,
    get_model,
    model_names,
)
from mm_mujoco.scenario import (
    COMPENSATION,
    MOTION_TYPES,
    CarSettings,
    EvadeSettings,
    GuidanceSettings,
    Motion,
    MujocoSettings,
    Scenario,
    SimSettings,
    guidance_dict,
    scenario_to_dict,
    settings_dict,
    steps_per_sample,
)

PAPER_CONFIG = "paper_3mm.yaml"
_METHODS = ("LSODA", "BDF", "Radau")
_ON_STALL = ("skip", "stop", "detour")
_FINAL_RECOVERY = ("detour", "replan", "reapproach")


def default_scenario_dict() -> dict[str, Any]:
    """Table II defaults (paper Sec. V) for everything but the obstacles: the one place defaults live."""
    return {
        "robot": {
            "links": [0.8, 0.8, 0.8],
            "platform": {"length": 1.8, "width": 0.8},
            "clearance": {"eps1": 0.1, "eps2": 0.1, "eps3": 0.2},
            "limits": {"v_max": 5.0, "omega_max": [1.0, 1.0, 1.0], "phi_max": 7 * math.pi / 18},
            "model": "paper",
            "car": settings_dict(CarSettings()),
        },
        "initial": {
            "ee": [5.0, 5.0],
            "theta": [0.0, math.pi / 3, -math.pi / 4, -math.pi / 4],
            "v0": 1.0,
            "omega": [0.05, 0.05, 0.05, 0.05],
        },
        "target": {"center": [49.0, 45.0], "radius": 0.5},
        "workspace": {"width": 50.0, "height": 50.0},
        "obstacles": {"ellipses": [], "rods": []},
        "gains": {"alpha": 1.0, "xi": 0.5, "beta": 2.5, "delta": 500.0},
        "sim": settings_dict(SimSettings()),
        "mujoco": settings_dict(MujocoSettings()),
        "guidance": guidance_dict(GuidanceSettings()),
    }


# ---------------------------------------------------------------- schema of allowed keys
# The allowed keys are the defaults' keys, plus what the defaults leave empty (the keys of a list's
# items, with their defaults) or out (optional blocks). A mapping's schema lists its keys; leaves
# are None; a list of mappings is a one-element list holding the item's schema.
MOTION_ITEM = {
    key: None
    for key in ("type", "velocity", "segment", "center", "omega", "waypoints", "speed", "loop", "spin")
}
ELLIPSE_ITEM = {
    "center": None,
    "axes": None,
    "angle": None,
    "gamma": 3.0,
    "motion": MOTION_ITEM,
}  # None: required
ROD_ITEM = {"start": None, "end": None, "sigma": 0.5, "motion": MOTION_ITEM}
_TEMPLATES: dict[str, Any] = {
    "obstacles": {
        "ellipses": [ELLIPSE_ITEM],
        "rods": [ROD_ITEM],
        "compensation": None,
        "random": {**RANDOM_DEFAULTS, "moving": {"fraction": None, "speed": None}},
    },
    "source": {"random_seed": None},
    "initial": {"phi": None, "gear": None},  # the car model's (robot_models.CarModel.initial_extras)
    # moving obstacles only (written when set)
    "guidance": {"replan": 0.0, "evade": {key: None for key in ("horizon", "clearance", "every", "pull")}},
}


def _schema_of(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {key: _schema_of(item) for key, item in value.items()}
    if isinstance(value, list) and value and isinstance(value[0], Mapping):
        return [_schema_of(value[0])]
    return None


def _with_templates(schema: dict[str, Any], templates: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(schema)
    for key, template in templates.items():
        if isinstance(template, Mapping) and isinstance(out.get(key), dict):
            out[key] = _with_templates(out[key], template)
        else:
            out[key] = _schema_of(template)
    return out


_SCHEMA: dict[str, Any] = _with_templates(_schema_of(default_scenario_dict()), _TEMPLATES)


def _check_keys(value: Any, schema: Any, path: str) -> None:
    if isinstance(schema, dict):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{path or 'scenario'}: expected a mapping, got {show(value)}")
        for key in value:
            if not isinstance(key, str) or key not in schema:
                close = difflib.get_close_matches(str(key), list(schema), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                where = f"{path}.{_key_text(key)}" if path else _key_text(key)
                allowed = ", ".join(schema)
                raise UnknownKeyError(f"{where}: unknown key{hint}; allowed here: {allowed}")
            _check_keys(value[key], schema[key], f"{path}.{key}" if path else key)
    elif isinstance(schema, list):
        if not isinstance(value, list):
            raise ConfigError(f"{path}: expected a list, got {show(value)}")
        for i, item in enumerate(value):
            _check_keys(item, schema[0], f"{path}[{i}]")


def _key_text(key: Any) -> str:
    """A key as a message shows it: as written, or quoted where it is empty or not printable
    (a newline in a key must not break the one-line message)."""
    text = str(key)
    return text if text and text.isprintable() and len(text) <= 60 else show(text)


# ---------------------------------------------------------------- typed leaf readers
def _number(value: Any, path: str) -> float:
    """A finite real number: Python's or NumPy's; never a bool, nor a string (``'0.5'`` is text)."""
    if not is_number(value):
        raise ConfigError(f"{path}: expected a number, got {show(value)}")
    try:
        value = float(value)
    except OverflowError:  # an integer past 1.8e308
        raise ConfigError(f"{path}: must be finite, got {magnitude(value)}") from None
    if not math.isfinite(value):
        raise ConfigError(f"{path}: must be finite, got {value}")
    return value


def _positive(value: Any, path: str) -> float:
    number = _number(value, path)
    if number <= 0:
        raise ConfigError(f"{path}: must be > 0, got {number:g}")
    return number


def _non_negative(value: Any, path: str) -> float:
    number = _number(value, path)
    if number < 0:
        raise ConfigError(f"{path}: must be >= 0, got {number:g}")
    return number


def _integer(value: Any, path: str, minimum: int = 0) -> int:
    return integer(value, path, minimum)  # finite, whole, and within int64 (bounds.py)


def _vector(
    value: Any,
    path: str,
    length: int | None,
    reader: Callable[[Any, str], float] = _number,
    what: str = "",
) -> np.ndarray:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{path}: expected a list of numbers, got {show(value)}")
    if length is not None and len(value) != length:
        raise ConfigError(f"{path}: expected {length} values{what}, got {len(value)}")
    return np.array([reader(v, f"{path}[{i}]") for i, v in enumerate(value)], dtype=float)


def _per_body(value: Any, path: str, n_bodies: int, reader=_positive) -> np.ndarray:
    """A scalar (the same for every body) or one value per body m = 0..n."""
    if isinstance(value, (list, tuple)):
        return _vector(value, path, n_bodies, reader, f" (one per body m = 0..{n_bodies - 1})")
    return np.full(n_bodies, reader(value, path))


def _gain(value: Any, path: str, shape: tuple[int, ...], meaning: str) -> np.ndarray:
    """A gain: a positive scalar, or the full list in the paper's order."""
    if not isinstance(value, (list, tuple)):
        return np.full(shape, _positive(value, path))
    flat = np.asarray(value, dtype=object).reshape(-1) if _is_nested(value) else value
    size = int(np.prod(shape))
    if len(flat) != size:
        raise ConfigError(f"{path}: expected a scalar or {size} values ({meaning}), got {len(flat)}")
    return np.array([_positive(v, f"{path}[{i}]") for i, v in enumerate(flat)]).reshape(shape)


def _is_nested(value: Sequence[Any]) -> bool:
    if not all(isinstance(v, (list, tuple)) for v in value):
        return False
    return len({len(v) for v in value}) == 1


# ---------------------------------------------------------------- loading
def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping with the strict loader (:mod:`mm_mujoco.config.yaml_io`); errors are ConfigErrors."""  # noqa: E501
    data = yaml_io.load_file(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {show(data)}")
    return data


def bundled_config_path(name: str = PAPER_CONFIG) -> Path:
    """Path of a config shipped inside the package (works from any folder)."""
    ref = resources.files("mm_mujoco") / "configs" / name
    with resources.as_file(ref) as path:
        return Path(path)


def bundled_config_dir() -> Path:
    """The folder of the configs shipped inside the package (``configs/`` in a checkout)."""
    with resources.as_file(resources.files("mm_mujoco") / "configs") as path:
        return Path(path)


def find_config(source: str | Path) -> Path:
    """The config file ``source`` names: the path itself where it exists (relative to the current
    folder), else the bundled config of that name from any folder (``obstacle_free``,
    ``obstacle_free.yaml``, ``configs/obstacle_free.yaml``, ``batch/ci_small``).

    Raises:
        ConfigError: neither exists ("no such config file").
    """
    path = Path(source)
    if path.exists() or path.is_absolute():
        return path
    parts = path.parts[1:] if path.parts[:1] == ("configs",) else path.parts
    if parts and ".." not in parts:
        name = Path(*parts)
        if name.suffix not in (".yaml", ".yml"):
            name = name.with_name(name.name + ".yaml")
        if (bundled := bundled_config_dir() / name).is_file():
            return bundled
    raise ConfigError(
        f"{path}: no such config file, nor a bundled config of that name (mm-mujoco configs lists them)"
    )


def bundled_configs() -> dict[str, str]:
    """Every bundled config's name (as :func:`find_config` takes it: ``paper_3mm``,
    ``batch/ci_small``) → the first sentence of its leading comment; scenarios, then batches."""
    root = bundled_config_dir()
    files = sorted(root.glob("*.yaml")) + sorted(root.glob("batch/*.yaml"))
    return {path.relative_to(root).with_suffix("").as_posix(): config_description(path) for path in files}


def config_description(path: Path, limit: int = 100) -> str:
    """The first sentence of a YAML file's leading comment (up to an indented example line), cut
    at its first colon, then at ``limit`` characters, when longer."""
    words = []
    for line in yaml_io.read_text(path).splitlines():
        if not line.startswith("#") or line.startswith("#  ") or not line.strip("# "):
            break
        words.append(line.lstrip("#").strip())
    text = " ".join(words)
    for end in (". ", "? "):
        if end in text:
            text = text[: text.index(end) + 1]
    if len(text) > limit and ": " in text:
        text = text[: text.index(": ")]
    return text if len(text) <= limit else text[: limit - 1].rstrip() + "…"


def set_dotted(raw: dict[str, Any], dotted_key: str, value: Any) -> None:
    """Set ``a.b.0.c`` in a nested mapping (list items by index).

    A key the mapping lacks starts from its default (``robot.links.0`` on a config without
    ``robot.links`` indexes the default links), else from an empty mapping.
    """
    parts = dotted_key.split(".")
    if not dotted_key or any(not p for p in parts):
        raise ConfigError(f"{show(dotted_key)}: not a dotted key like gains.delta")
    node: Any = raw
    default: Any = default_scenario_dict()
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(_key_text(p) for p in parts[: i + 1])
        if isinstance(node, list):
            if not re.fullmatch(r"-?[0-9]+", part) or not -len(node) <= int(part) < len(node):
                raise ConfigError(f"{where}: no list item {_key_text(part)} (the list has {len(node)})")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
            default = default[int(part)] if isinstance(default, list) and int(part) < len(default) else None
        elif isinstance(node, dict):
            default = default.get(part) if isinstance(default, dict) else None
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, copy.deepcopy(default) if default is not None else {})
        else:
            raise ConfigError(f"{where}: cannot set a key inside {show(node)}")


def parse_override(text: str) -> tuple[str, Any]:
    """``key.path=value`` with the value read as YAML (``--set gains.delta=100``)."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set {text!r}: expected key.path=value")
    return key.strip(), yaml_io.loads(value, f"--set {_key_text(key.strip())}")


def _merge(base: dict[str, Any], update: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_scenario(
    source: str | Path | Mapping[str, Any] | None = None,
    *,
    seed: int | None = None,
    overrides: Sequence[tuple[str, Any]] = (),
    plan: bool = True,
) -> Scenario:
    """Load, validate and resolve a scenario.

    Args:
        source: a YAML path or a bundled config's name (:func:`find_config`), an already-parsed
            mapping, or None for the bundled paper scenario.
        seed: replaces ``obstacles.random.seed`` (the scenario must have a ``random`` block).
        overrides: ``(dotted.key, value)`` pairs applied before validation.
        plan: plan the guidance (a route's waypoints); False validates it only (the size of the
            plan included), for callers that never run the scenario (``mm-mujoco model``).

    Raises:
        ConfigError (or a subclass) with a one-line message naming the field.
    """
    if source is None:
        source = bundled_config_path()
    raw = dict(source) if isinstance(source, Mapping) else load_yaml(find_config(source))
    raw = copy.deepcopy(raw)
    _check_keys(raw, _SCHEMA, "")
    for key, value in overrides:
        set_dotted(raw, key, value)
    if seed is not None:
        random_block = raw.get("obstacles", {}).get("random")
        if not isinstance(random_block, dict):
            raise ConfigError("--seed: the scenario has no obstacles.random block to seed")
        random_block["seed"] = seed
    _check_keys(raw, _SCHEMA, "")
    return resolve(raw, plan=plan)


def resolve(raw: Mapping[str, Any], *, plan: bool = True) -> Scenario:
    """Validate a raw mapping (already key-checked) over the defaults and build the Scenario
    (``plan``: as in :func:`load_scenario`)."""
    # a huge or tiny value overflows to inf on its way to its refusal (or is inf-safe, as a far
    # obstacle): numpy's warnings would print lines around the one-line error
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        return _resolve(raw, plan)


def _resolve(raw: Mapping[str, Any], plan: bool) -> Scenario:
    cfg = _merge(default_scenario_dict(), raw)
    base = _robot_fields(cfg["robot"])
    n = base["links"].size
    model = get_model(base["model"])
    base["initial_state"] = _initial_state(cfg["initial"], raw.get("initial") or {}, n, model)
    base["state_names"] = model.state_names(n)
    base.update(_target_and_workspace(cfg, base))
    base.update(_gains(cfg["gains"], n))
    base["sim"] = _sim_settings(cfg["sim"])
    base["mujoco"] = _mujoco_settings(cfg["mujoco"])
    steps_per_sample(base["sim"], base["mujoco"])
    run_length(base["sim"].t_max, base["sim"].output_dt, base["mujoco"].timestep)
    ellipses = _explicit_ellipses(_items(cfg["obstacles"], "ellipses"), n)
    rods = _explicit_rods(_items(cfg["obstacles"], "rods"), n)
    motions = _explicit_motions(cfg["obstacles"], base["workspace"])
    random_block = cfg["obstacles"].get("random")
    source_block = cfg.get("source") or {}
    random_seed = None
    if random_block is not None:
        from mm_mujoco.config.random_layout import draw_layout, draw_motions

        random_seed, extra_ellipses, extra_rods = draw_layout(
            random_block, _scenario(base, ellipses, rods, None), "obstacles.random"
        )
        more = draw_motions(random_block, len(extra_ellipses[0]), len(extra_rods[0]), "obstacles.random")
        ellipses = [np.concatenate([a, b]) for a, b in zip(ellipses, extra_ellipses, strict=True)]
        rods = [np.concatenate([a, b]) for a, b in zip(rods, extra_rods, strict=True)]
        motions = (motions[0] + more[0], motions[1] + more[1])
    elif "random_seed" in source_block:
        random_seed = _integer(source_block["random_seed"], "source.random_seed")
    scenario = _scenario(base, ellipses, rods, random_seed)
    scenario = _with_motions(scenario, motions, cfg["obstacles"].get("compensation", "none"))
    check_initial_domain(scenario)
    return _with_guidance(scenario, cfg["guidance"], plan)


def _items(obstacles: Mapping[str, Any], kind: str) -> list[Any]:
    """The explicit obstacles of a kind, counted before they are read (:data:`MAX_OBSTACLES`)."""
    items = obstacles.get(kind) or []
    at_most(len(items), MAX_OBSTACLES, f"obstacles.{kind}", kind)
    return items


def _robot_fields(robot: Mapping[str, Any]) -> dict[str, Any]:
    """``robot:``: links, platform size, clearances and limits."""
    if isinstance(robot["links"], (list, tuple)):
        at_most(len(robot["links"]), MAX_LINKS, "robot.links", "links")
    links = _vector(robot["links"], "robot.links", None, _positive)
    if links.size == 0:
        raise ConfigError("robot.links: need at least one link")
    n = links.size
    clear = robot["clearance"]
    eps = {k: _non_negative(clear[k], f"robot.clearance.{k}") for k in ("eps1", "eps2", "eps3")}
    lim = robot["limits"]
    phi_max = _positive(lim["phi_max"], "robot.limits.phi_max")
    if phi_max >= math.pi / 2:
        raise ConfigError(f"robot.limits.phi_max: must be in (0, π/2), got {phi_max:g}")
    model = robot["model"]
    if model not in model_names():
        raise ConfigError(f"robot.model: {show(model)} is not one of {', '.join(model_names())}")
    return dict(
        model=model,
        car=_car_settings(robot["car"]),
        links=links,
        platform_length=_positive(robot["platform"]["length"], "robot.platform.length"),
        platform_width=_positive(robot["platform"]["width"], "robot.platform.width"),
        v_max=_positive(lim["v_max"], "robot.limits.v_max"),
        omega_max=_vector(lim["omega_max"], "robot.limits.omega_max", n, _positive, f" (n = {n})"),
        phi_max=phi_max,
        **eps,
    )


def _initial_state(
    init: Mapping[str, Any], given: Mapping[str, Any], n: int, model: RobotModel
) -> np.ndarray:
    """``initial:`` as the model's state (the paper's x = (x, y, θ0..θn, v0, ω0..ωn); the car's
    lists ω1..ωn and adds ``phi`` and ``gear``). ``given`` is what the config itself gave."""
    labels = model.omega_labels(n)
    omega = init["omega"] if "omega" in given else model.default_omega(init["omega"])
    extras = {}
    for key, default in model.initial_extras.items():
        extras[key] = _number(init[key], f"initial.{key}") if key in init else default
    for key in ("phi", "gear"):
        if key in init and key not in model.initial_extras:
            raise ConfigError(f"initial.{key}: only for robot.model: car (this is {model.name})")
    if "gear" in extras and not -1.0 <= extras["gear"] <= 1.0:
        gear = extras["gear"]
        raise ConfigError(f"initial.gear: must be in [-1, 1] (1 forward, -1 reverse), got {gear:g}")
    return model.initial_state(
        _vector(init["ee"], "initial.ee", 2),
        _vector(init["theta"], "initial.theta", n + 1, what=f" (θ0..θ{n})"),
        _number(init["v0"], "initial.v0"),
        _vector(omega, "initial.omega", len(labels), what=f" ({labels[0]}..{labels[-1]})"),
        extras,
    )


def _target_and_workspace(cfg: Mapping[str, Any], robot: Mapping[str, Any]) -> dict[str, Any]:
    """``target:`` inside ``workspace:``, which must exceed 2Σr_m per side (paper Sec. III-B-1)."""
    target = _vector(cfg["target"]["center"], "target.center", 2)
    ws = np.array(
        [
            _positive(cfg["workspace"]["width"], "workspace.width"),
            _positive(cfg["workspace"]["height"], "workspace.height"),
        ]
    )
    if not (0 < target[0] < ws[0] and 0 < target[1] < ws[1]):
        raise ConfigError(
            f"target.center: {target.tolist()} is outside the workspace (0, {ws[0]:g}) × (0, {ws[1]:g})"
        )
    lengths = np.concatenate([[robot["platform_length"]], robot["links"]])
    from mm_mujoco.lbcs.kinematics import protective_radii

    radii = protective_radii(lengths, robot["platform_width"], robot["eps1"], robot["eps2"], robot["eps3"])
    if min(ws) <= 2 * radii.sum():
        raise ConfigError(
            f"workspace: {ws[0]:g} × {ws[1]:g} is too small for the robot; both sides must exceed "
            f"2Σr_m = {2 * radii.sum():.3f} m (paper Sec. III-B-1)"
        )
    return dict(
        target_center=target,
        target_radius=_positive(cfg["target"]["radius"], "target.radius"),
        workspace=ws,
    )


def _gains(gains: Mapping[str, Any], n: int) -> dict[str, np.ndarray]:
    """``gains:``, each a positive scalar or the full list in the paper's order."""
    speeds = f"n+2 = {n + 2}: v0, ω0, ω1..ω{n}"
    return dict(
        alpha=_gain(
            gains["alpha"],
            "gains.alpha",
            (n + 1, 4),
            f"(n+1)×4 = {n + 1}×4, per body: left, lower, right, upper",
        ),
        xi=_gain(gains["xi"], "gains.xi", (2 * n - 1,), f"2n−1 = {2 * n - 1}, S_1..S_{2 * n - 1}"),
        beta=_gain(gains["beta"], "gains.beta", (n + 2,), speeds),
        delta=_gain(gains["delta"], "gains.delta", (n + 2,), speeds),
    )


def _scenario(base: dict[str, Any], ellipses, rods, seed: int | None) -> Scenario:
    return Scenario(
        **base,
        ellipse_center=ellipses[0],
        ellipse_axes=ellipses[1],
        ellipse_angle=ellipses[2],
        ellipse_gamma=ellipses[3],
        rod_start=rods[0],
        rod_end=rods[1],
        rod_sigma=rods[2],
        random_seed=seed,
    )


def _explicit_ellipses(items: list[Any], n: int) -> list[np.ndarray]:
    centers, axes, angles, gammas = [], [], [], []
    for i, item in enumerate(items):
        path = f"obstacles.ellipses[{i}]"
        for key in ("center", "axes", "angle"):
            if key not in item:
                raise ConfigError(f"{path}.{key}: missing")
        centers.append(_vector(item["center"], f"{path}.center", 2))
        axes.append(_vector(item["axes"], f"{path}.axes", 2, _positive, " (A, B)"))
        angles.append(_number(item["angle"], f"{path}.angle"))
        gammas.append(_per_body(item.get("gamma", ELLIPSE_ITEM["gamma"]), f"{path}.gamma", n + 1))
    return [
        np.array(centers).reshape(-1, 2),
        np.array(axes).reshape(-1, 2),
        np.array(angles).reshape(-1),
        np.array(gammas).reshape(-1, n + 1),
    ]


def _explicit_rods(items: list[Any], n: int) -> list[np.ndarray]:
    starts, ends, sigmas = [], [], []
    for i, item in enumerate(items):
        path = f"obstacles.rods[{i}]"
        for key in ("start", "end"):
            if key not in item:
                raise ConfigError(f"{path}.{key}: missing")
        start = _vector(item["start"], f"{path}.start", 2)
        end = _vector(item["end"], f"{path}.end", 2)
        if np.allclose(start, end):
            raise ConfigError(f"{path}: start and end coincide ({start.tolist()}); a rod needs length")
        starts.append(start)
        ends.append(end)
        sigmas.append(_per_body(item.get("sigma", ROD_ITEM["sigma"]), f"{path}.sigma", n + 1))
    return [
        np.array(starts).reshape(-1, 2),
        np.array(ends).reshape(-1, 2),
        np.array(sigmas).reshape(-1, n + 1),
    ]


def _explicit_motions(block: Mapping[str, Any], workspace: np.ndarray) -> tuple[list, list]:
    """``motion:`` of every explicit ellipse and rod (None for a fixed one)."""
    out: tuple[list, list] = ([], [])
    for kind, motions in zip(("ellipses", "rods"), out, strict=True):
        for i, item in enumerate(block.get(kind) or []):
            path = f"obstacles.{kind}[{i}].motion"
            raw = item.get("motion")
            motions.append(None if raw is None else read_motion(raw, path, workspace, kind == "ellipses"))
    return out


def _with_motions(scenario: Scenario, motions: tuple[list, list], compensation: Any) -> Scenario:
    """The scenario with its obstacles' motions (fixed: unchanged) and ``obstacles.compensation``."""
    from dataclasses import replace

    if compensation not in COMPENSATION:
        raise ConfigError(
            f"obstacles.compensation: {show(compensation)} is not one of {', '.join(COMPENSATION)}"
        )
    if compensation != "none" and scenario.model != "paper":
        raise ConfigError(f"obstacles.compensation: {compensation} is for robot.model: paper only")
    ell, rod = motions
    if not any(m is not None for m in (*ell, *rod)):
        return replace(scenario, compensation=compensation)
    for kind, items, centres in (
        ("ellipses", ell, scenario.ellipse_center),
        ("rods", rod, 0.5 * (scenario.rod_start + scenario.rod_end)),
    ):
        for i, motion in enumerate(items):
            if motion is not None:
                _check_motion_start(motion, centres[i], f"obstacles.{kind}[{i}].motion")
    return replace(scenario, ellipse_motion=tuple(ell), rod_motion=tuple(rod), compensation=compensation)


# keys each motion type takes (spin: any ellipse's); MOTION_ITEM lists them all
_MOTION_KEYS = {
    None: (),
    "linear": ("velocity", "segment"),
    "circle": ("center", "omega"),
    "path": ("waypoints", "speed", "loop"),
}


def _speed(value: Any, path: str) -> float:
    """A speed [m/s] in [0, MAX_OBSTACLE_SPEED]."""
    speed = _non_negative(value, path)
    if speed > MAX_OBSTACLE_SPEED:
        raise ConfigError(f"{path}: must be <= {MAX_OBSTACLE_SPEED:g} m/s, got {speed:g}")
    return speed


def _rate(value: Any, path: str) -> float:
    """An angular rate [rad/s] in [−MAX_OBSTACLE_RATE, MAX_OBSTACLE_RATE]."""
    rate = _number(value, path)
    if abs(rate) > MAX_OBSTACLE_RATE:
        raise ConfigError(f"{path}: |{rate:g}| exceeds {MAX_OBSTACLE_RATE:g} rad/s")
    return rate


def _inside(point: np.ndarray, workspace: np.ndarray, path: str) -> None:
    if not (np.all(point > 0) and np.all(point < workspace)):
        raise ConfigError(f"{path}: {point.tolist()} is outside the workspace")


def read_motion(raw: Any, path: str, workspace: np.ndarray, ellipse: bool) -> Motion:
    """One obstacle's ``motion:`` (:class:`Motion`; lbcs.motion for what each type does)."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{path}: expected a mapping like {{type: linear, velocity: [0.2, 0.0]}}")
    kind = raw.get("type")
    if kind is not None and kind not in MOTION_TYPES:
        raise ConfigError(f"{path}.type: {show(kind)} is not one of {', '.join(MOTION_TYPES)}")
    if kind is None and "spin" not in raw:
        raise ConfigError(f"{path}.type: missing (one of {', '.join(MOTION_TYPES)})")
    for key in raw:
        if key not in ("type", "spin", *_MOTION_KEYS[kind]):
            raise ConfigError(
                f"{path}.{key}: not a key of type {kind} (it takes {', '.join(_MOTION_KEYS[kind])})"
            )
    if "spin" in raw and not ellipse:
        raise ConfigError(f"{path}.spin: only an ellipse turns")
    for key in _MOTION_KEYS[kind]:
        if key not in raw and key not in ("segment", "loop"):
            raise ConfigError(f"{path}.{key}: missing")
    values: dict[str, Any] = {"type": kind, "spin": _rate(raw.get("spin", 0.0), f"{path}.spin")}
    if kind == "linear":
        velocity = _vector(raw["velocity"], f"{path}.velocity", 2)
        _speed(float(np.hypot(*velocity)), f"{path}.velocity")
        values.update(
            velocity=tuple(velocity.tolist()),
            segment=_non_negative(raw.get("segment", 0.0), f"{path}.segment"),
        )
    elif kind == "circle":
        center = _vector(raw["center"], f"{path}.center", 2)
        _inside(center, workspace, f"{path}.center")
        values.update(center=tuple(center.tolist()), omega=_rate(raw["omega"], f"{path}.omega"))
    elif kind == "path":
        points = raw["waypoints"]
        if not isinstance(points, list) or not 1 <= len(points) <= MAX_PATH_WAYPOINTS:
            raise ConfigError(
                f"{path}.waypoints: expected 1..{MAX_PATH_WAYPOINTS} points [x, y], got {show(points)}"
            )
        waypoints = [_vector(p, f"{path}.waypoints[{i}]", 2) for i, p in enumerate(points)]
        for i, point in enumerate(waypoints):
            _inside(point, workspace, f"{path}.waypoints[{i}]")
        loop = raw.get("loop", True)
        if not isinstance(loop, bool):
            raise ConfigError(f"{path}.loop: expected true or false, got {show(loop)}")
        values.update(
            waypoints=tuple(tuple(w.tolist()) for w in waypoints),
            loop=loop,
            speed=_speed(raw["speed"], f"{path}.speed"),
        )
    return Motion(**values)


def _check_motion_start(motion: Motion, start: np.ndarray, path: str) -> None:
    """What needs the obstacle's start (its reference point at t = 0): a circle's radius > 0,
    a path's edges of nonzero length, the circle's speed within bounds."""
    if motion.type == "circle":
        radius = math.dist(start, motion.center)
        if radius < 1e-9:
            raise ConfigError(
                f"{path}.center: is the obstacle's own start {start.tolist()}; the circle needs a radius"
            )
        _speed(abs(motion.omega) * radius, f"{path}.omega (× radius {radius:g} m)")
    if motion.type == "path":
        points = np.vstack([start, np.asarray(motion.waypoints)])
        edges = np.diff(np.vstack([points, points[:1]]) if motion.loop else points, axis=0)
        short = np.hypot(edges[:, 0], edges[:, 1]) < 1e-9
        if short.any():
            raise ConfigError(
                f"{path}.waypoints: edge {int(np.argmax(short))} has zero length (a repeated point)"
            )


def _car_settings(block: Mapping[str, Any]) -> CarSettings:
    """``robot.car:`` over the defaults: every constant positive, φ_s/φ_max < 1, k_s > 1."""
    out = {name: _positive(value, f"robot.car.{name}") for name, value in block.items()}
    if out["steer_limit"] >= 1.0:
        raise ConfigError(
            f"robot.car.steer_limit: must be < 1 (φ_s below the lock φ_max), got {out['steer_limit']:g}"
        )
    if out["gear_gain"] <= 1.0:
        raise ConfigError(
            f"robot.car.gear_gain: must be > 1 (the gear needs two stable states), got {out['gear_gain']:g}"
        )
    return CarSettings(**out)


def _sim_settings(block: Mapping[str, Any]) -> SimSettings:
    method = block["method"]
    if method not in _METHODS:
        raise ConfigError(f"sim.method: {show(method)} is not one of {', '.join(_METHODS)}")
    values = {
        name: _positive(block[name], f"sim.{name}")
        for name in ("t_max", "output_dt", "rtol", "atol", "speed_tol", "stall_tol")
    }
    for name in ("stall_dwell", "max_step_rate"):
        values[name] = _non_negative(block[name], f"sim.{name}")
    return SimSettings(method=method, **values)


def _mujoco_settings(block: Mapping[str, Any]) -> MujocoSettings:
    values: dict[str, Any] = {}
    for f in fields(MujocoSettings):
        default = getattr(MujocoSettings(), f.name)
        path = f"mujoco.{f.name}"
        value = block[f.name]
        if f.name == "platform":  # a name; the MuJoCo layer resolves it (api.check_names)
            if not isinstance(value, str) or not value:
                raise ConfigError(f"{path}: expected a platform name, got {show(value)}")
            values[f.name] = value
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"{path}: expected true or false, got {show(value)}")
            values[f.name] = value
        elif isinstance(default, int):
            values[f.name] = _integer(value, path, minimum=1)
        elif isinstance(default, float):
            values[f.name] = _positive(value, path)
        else:
            values[f.name] = value
    return MujocoSettings(**values)


def _guidance_settings(block: Mapping[str, Any], scenario: Scenario) -> GuidanceSettings:
    """``guidance:``: the mode, its planner settings and (in a resolved scenario) the waypoints."""
    from mm_mujoco.guidance import mode_names

    mode, on_stall = block["mode"], block["on_stall"]
    if mode not in mode_names():
        raise ConfigError(f"guidance.mode: {show(mode)} is not one of {', '.join(mode_names())}")
    if on_stall not in _ON_STALL:
        raise ConfigError(f"guidance.on_stall: {show(on_stall)} is not one of {', '.join(_ON_STALL)}")
    values: dict[str, Any] = {
        k: _positive(block[k], f"guidance.{k}") for k in ("grid", "spacing", "switch_radius")
    }
    if values["grid"] > min(scenario.workspace) / 4:
        raise ConfigError(f"guidance.grid: {values['grid']:g} m is too coarse for the workspace")
    waypoints = _waypoints([] if block["waypoints"] is None else block["waypoints"], mode, scenario)
    margin = _non_negative(block["margin"], "guidance.margin")
    more: dict[str, Any] = {
        k: _non_negative(block[k], f"guidance.{k}") for k in ("lookahead", "stretch", "patience")
    }
    more["replan"] = _non_negative(block.get("replan", 0.0), "guidance.replan")
    if more["replan"] and not scenario.moving:
        raise ConfigError(
            "guidance.replan: only with moving obstacles (a fixed layout's route does not change)"
        )
    if more["replan"] and mode == "none":
        raise ConfigError("guidance.replan: only with guidance.mode: route")
    more["evade"] = _evade(block.get("evade"), mode)
    pull = _number(block["pull"], "guidance.pull")
    if pull < 1.0:
        raise ConfigError(f"guidance.pull: must be >= 1 (1: the paper's δ), got {pull:g}")
    final: dict[str, Any] = _final_recovery(block, mode)
    return GuidanceSettings(
        mode=mode, on_stall=on_stall, margin=margin, waypoints=waypoints, pull=pull, **values, **more, **final
    )


# bounds of guidance.evade: (lowest, highest, whether the lowest is allowed)
_EVADE_BOUNDS = {
    "horizon": (0.0, 60.0, False),
    "clearance": (0.0, 10.0, True),
    "every": (0.0, 60.0, False),
    "pull": (1.0, 100.0, True),
}


def _evade(block: Any, mode: str) -> EvadeSettings | None:
    """``guidance.evade`` (a mapping; its missing keys take their defaults), mode route only; with
    no moving obstacle it never acts (a speed sweep's speed 0 is the fixed layout's run). Bounds:
    :data:`_EVADE_BOUNDS`, and every at most the horizon."""
    if block is None:
        return None
    if not isinstance(block, Mapping):
        raise ConfigError(
            f"guidance.evade: expected a mapping (horizon, clearance, every, pull), got {show(block)}"
        )
    if mode != "route":
        raise ConfigError("guidance.evade: only with guidance.mode: route")
    values = settings_dict(EvadeSettings())
    for key, (low, high, closed) in _EVADE_BOUNDS.items():
        if block.get(key) is None:
            continue
        number = _number(block[key], f"guidance.evade.{key}")
        if number < low or (number == low and not closed) or number > high:
            left = "[" if closed else "("
            raise ConfigError(f"guidance.evade.{key}: must be in {left}{low:g}, {high:g}], got {number:g}")
        values[key] = number
    if values["every"] > values["horizon"]:
        raise ConfigError(
            f"guidance.evade.every: must be at most the horizon ({values['horizon']:g} s), "
            f"got {values['every']:g}"
        )
    return EvadeSettings(**values)


def _final_recovery(block: Mapping[str, Any], mode: str) -> dict[str, Any]:
    """``guidance.final_patience`` (≥ 0 s, 0: off; needs mode route), ``guidance.final_retries`` (≥ 1)
    and ``guidance.final_recovery`` (detour | replan | reapproach)."""
    patience = _non_negative(block["final_patience"], "guidance.final_patience")
    if patience > 0 and mode != "route":
        raise ConfigError("guidance.final_patience: only with guidance.mode: route")
    recovery = block["final_recovery"]
    if recovery not in _FINAL_RECOVERY:
        allowed = ", ".join(_FINAL_RECOVERY)
        raise ConfigError(f"guidance.final_recovery: {show(recovery)} is not one of {allowed}")
    retries = _integer(block["final_retries"], "guidance.final_retries", 1)
    return {"final_patience": patience, "final_retries": retries, "final_recovery": recovery}


def _waypoints(items: Any, mode: str, scenario: Scenario) -> np.ndarray:
    """Recorded waypoints: [x, y] pairs inside the workspace, the last one the target."""
    if not isinstance(items, list):
        raise ConfigError(f"guidance.waypoints: expected a list of [x, y], got {show(items)}")
    from mm_mujoco.guidance.planner import MAX_WAYPOINTS

    at_most(len(items), MAX_WAYPOINTS, "guidance.waypoints", "waypoints")
    points = np.array([_vector(p, f"guidance.waypoints[{i}]", 2) for i, p in enumerate(items)])
    if not len(points):
        return np.empty((0, 2))
    if mode == "none":
        raise ConfigError("guidance.waypoints: only with guidance.mode: route")
    if not np.allclose(points[-1], scenario.target_center, rtol=0.0, atol=1e-9):
        raise ConfigError(f"guidance.waypoints: the last one {points[-1].tolist()} must be target.center")
    inside = (points > 0).all(axis=1) & (points < scenario.workspace).all(axis=1)
    if not inside.all():
        i = int(np.argmin(inside))
        raise ConfigError(f"guidance.waypoints[{i}]: {points[i].tolist()} is outside the workspace")
    return points


def _with_guidance(scenario: Scenario, block: Mapping[str, Any], plan: bool) -> Scenario:
    """The scenario with its guidance validated, its plan's size checked, and (``plan``) planned
    (mode none: unchanged)."""
    from dataclasses import replace

    from mm_mujoco.guidance import get_mode

    settings = _guidance_settings(block, scenario)
    scenario = replace(scenario, guidance=settings)
    mode = get_mode(settings.mode)
    mode.check(scenario)
    return replace(scenario, guidance=mode.plan(scenario)) if plan else scenario


def save_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write the resolved scenario as YAML (loading it back gives an equal Scenario)."""
    text = yaml.safe_dump(scenario_to_dict(scenario), sort_keys=False, default_flow_style=None, width=100)
    Path(path).write_text(text, encoding="utf-8")


__all__ = [
    "FAMILIES",
    "PAPER_CONFIG",
    "PlacementError",
    "body_name",
    "bundled_config_dir",
    "bundled_config_path",
    "bundled_configs",
    "config_description",
    "check_initial_domain",
    "default_scenario_dict",
    "domain_violations",
    "find_config",
    "load_scenario",
    "load_yaml",
    "parse_override",
    "resolve",
    "save_scenario",
    "set_dotted",
]
