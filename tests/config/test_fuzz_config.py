"""Property-based tests (Hypothesis) of the config loader and the ``--set`` parser.

Any YAML document, mapping or override either loads or raises a ConfigError whose message is one
line naming a key (or the file, for text that is not YAML), never another exception; and neither
loading nor refusing allocates more than :data:`PEAK_BYTES` (tracemalloc). The planner's cell
bound is lowered to :data:`FUZZ_CELLS` (the bundled 0.25 m grid on 50 m fits) so that a fine grid
is refused, as the full bound refuses a finer one, in milliseconds; and the process may map only
:data:`GUARD_BYTES` more while these tests run, so a loader that allocates before it checks fails
with a MemoryError instead of taking the machine's memory.

The cases are structurally plausible configs (the bundled configs and two small ones, their real
keys set to odd values: huge, tiny, negative, NaN numbers, big integers, strings, lists, nested
mappings, booleans, deleted) and raw text (YAML fragments that have broken loaders, arbitrary
text). The corpus is derandomized and small (a few seconds); ``MM_MUJOCO_FUZZ_EXAMPLES=N`` runs
N examples per test instead of 60, ``MM_MUJOCO_FUZZ_RANDOM=1`` draws new ones.
"""

from __future__ import annotations

import copy
import math
import os
import re
import resource
import tempfile
import tracemalloc
import warnings
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from mm_mujoco.config.load import default_scenario_dict, load_scenario, load_yaml, parse_override
from mm_mujoco.errors import ConfigError, UnknownKeyError
from mm_mujoco.guidance import planner

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
PEAK_BYTES = 64 * 2**20
GUARD_BYTES = 2 * 2**30
FUZZ_CELLS = 50_000

# MM_MUJOCO_FUZZ_EXAMPLES=N runs N examples per test, MM_MUJOCO_FUZZ_RANDOM=1 new ones each time
# (a campaign longer than CI's)
FUZZ = settings(
    max_examples=int(os.environ.get("MM_MUJOCO_FUZZ_EXAMPLES", "60")),
    deadline=None,
    derandomize=not os.environ.get("MM_MUJOCO_FUZZ_RANDOM"),
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# ---------------------------------------------------------------- the real configs and keys
_SMALL = {
    "workspace": {"width": 20.0, "height": 20.0},
    "target": {"center": [15.0, 14.0], "radius": 0.5},
    "obstacles": {"random": {"seed": 0, "ellipses": 3, "rods": 3}},
    "sim": {"t_max": 30.0},
}
_SMALL_GUIDED = copy.deepcopy(_SMALL) | {"guidance": {"mode": "route", "grid": 0.25, "spacing": 3.0}}
# cheap ones first: Hypothesis shrinks towards the first
BASES = [_SMALL, _SMALL_GUIDED] + [load_yaml(p) for p in sorted(CONFIGS.glob("*.yaml"))]


def _paths(node, prefix=()):
    """Every path of a nested config (mappings by key, lists by index), blocks included."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for i, value in enumerate(node[:3]):
            out += _paths(value, (*prefix, i))
    return out


_ITEMS = {
    ("obstacles", "ellipses", 0): {"center": [10.0, 10.0], "axes": [1.0, 0.5], "angle": 0.3, "gamma": 3.0},
    ("obstacles", "rods", 0): {"start": [8.0, 12.0], "end": [9.0, 12.5], "sigma": 0.5},
    ("guidance", "waypoints", 0): [10.0, 10.0],
}
_TEMPLATE_PATHS = [
    ("obstacles", "random", k) for k in ("seed", "ellipses", "rods", "margin", "max_attempts")
] + [
    ("source", "random_seed"),
    ("initial", "phi"),
    ("initial", "gear"),
]
PATHS = sorted(
    {p for base in [default_scenario_dict(), *BASES] for p in _paths(base)}
    | {(*item, *sub) for item, value in _ITEMS.items() for sub in [(), *_paths(value)]}
    | set(_TEMPLATE_PATHS),
    key=lambda p: (len(p), tuple(map(str, p))),
)
KEY_NAMES = sorted({str(part) for path in PATHS for part in path if isinstance(part, str)})
TOP_KEYS = {path[0] for path in PATHS}

# ---------------------------------------------------------------- odd values
_ODD_NUMBERS = [
    0,
    1,
    -1,
    0.0,
    -0.0,
    1e-300,
    5e-324,
    -1e-9,
    1e300,
    -1e300,
    1.7976931348623157e308,
    math.inf,
    -math.inf,
    math.nan,
    2**53 + 1,
    2**63,
    2**64,
    -(2**63) - 1,
    10**400,
    0.001,
    0.02,
    0.25,
    0.5,
    3.0,
    50.0,
    1000,
    1001,
    1e6,
    1e9,
]
_WORDS = [
    "route",
    "none",
    "car",
    "paper",
    "wheeled",
    "ideal",
    "LSODA",
    "BDF",
    "Radau",
    "detour",
    "skip",
    "stop",
    "1e3",
    "0.5",
    ".nan",
    "-.inf",
    "0x10",
    "",
    " ",
    "null",
    "∞",
    "²",
]
ODD_NUMBERS = st.sampled_from(_ODD_NUMBERS)
NUMBERS = st.one_of(ODD_NUMBERS, st.floats(), st.integers(-(2**70), 2**70), st.integers(-3, 60))
SCALARS = st.one_of(
    ODD_NUMBERS, NUMBERS, st.booleans(), st.none(), st.sampled_from(_WORDS), st.text(max_size=10)
)
VALUES = st.recursive(
    SCALARS,
    lambda kids: st.one_of(
        st.lists(kids, max_size=5),
        st.lists(NUMBERS, min_size=1, max_size=7),  # number lists of the wrong length
        st.dictionaries(st.one_of(st.sampled_from(KEY_NAMES), st.text(max_size=6)), kids, max_size=3),
    ),
    max_leaves=8,
)
_DELETE = object()


def _put(config: dict, path: tuple, value) -> None:
    """Set (or delete) ``path`` in a nested config, making the mappings and lists on the way."""
    node = config
    for i, part in enumerate(path[:-1]):
        if isinstance(node, dict):
            if not isinstance(node.get(part), (dict, list)):
                node[part] = [] if isinstance(path[i + 1], int) else {}
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int):
            while len(node) <= part:
                node.append(copy.deepcopy(_ITEMS.get(path[: i + 1], {})))
            node = node[part]
        else:
            return  # a scalar where the path goes on: the mutation does not apply
    last = path[-1]
    if isinstance(node, dict):
        if value is _DELETE:
            node.pop(last, None)
        else:
            node[last] = value
    elif isinstance(node, list) and isinstance(last, int):
        while len(node) <= last:
            node.append(copy.deepcopy(_ITEMS.get(path, 0.0)))
        if value is _DELETE:
            del node[last]
        else:
            node[last] = value


@st.composite
def mutated_configs(draw) -> dict:
    """A bundled or small config with one to three of its real keys set to odd values (or deleted)."""
    config = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        original = st.just(copy.deepcopy(_ITEMS.get(path, 1.0)))
        value = draw(st.one_of(ODD_NUMBERS, VALUES, st.just(_DELETE), original))
        _put(config, path, value)
    return config


# YAML that has broken loaders: tags, aliases, anchors, merges, nesting, duplicates, big numbers
_FRAGMENTS = [
    "robot: !!python/object/apply:os.system [echo hi]",
    "sim: !!python/name:os.system",
    "a: &a [*a]",
    "base: &b {t_max: 1}\nsim:\n  <<: *b\n  t_max: 2",
    "sim:\n  <<: *nope",
    "? [a, b]\n: 1",
    "? {a: 1}\n: 2",
    "robot: {links: !!binary aGVsbG8=}",
    "initial: {ee: 2001-12-14}",
    "sim: {t_max: !!timestamp 2001-12-14t21:59:43.10-05:00}",
    "gains: !!set {delta, alpha}",
    "sim: {t_max: 1" + "0" * 5000 + "}",
    "sim: {t_max: 1e400}",
    "sim: {t_max: -.inf}",
    "robot: {links: [0.8, 0.8" + ", 0.8" * 300 + "]}",
    "sim:\n" + "- " * 100 + "1",
    "[" * 80 + "]" * 80,
    "sim: {t_max: 1}\nsim: {t_max: 2}",
    "---\nsim: {}\n---\nrobot: {}",
    "%YAML 1.1\n---\n{}",
    "%TAG !x! tag:example.com,2000:\n---\n!x!foo bar",
    "robot:\n\tlinks: [1]",
    "'unterminated",
    "{robot: {links: [1, 2}",
    "",
    "~",
    "- 1\n- 2",
    "42",
    "\ufeffsim: {t_max: 10}",
    "guidance: {mode: route, grid: 0.01}",
    "guidance: {mode: route, spacing: 0.0001}",
    "obstacles: {random: {ellipses: 1000, rods: 1000, max_attempts: 1}}",
    "mujoco: {timestep: 1e-300, control_every: 1e308}",
]
RAW_TEXT = st.one_of(
    st.sampled_from(_FRAGMENTS),
    st.lists(st.sampled_from(_FRAGMENTS), min_size=2, max_size=4).map("\n".join),
    mutated_configs().map(lambda c: yaml.safe_dump(c, sort_keys=False, default_flow_style=None)),
    st.text(max_size=200),
)

# ---------------------------------------------------------------- --set overrides
_ODD_KEYS = [
    "",
    ".",
    "a..b",
    ".gains",
    "gains.",
    "robot.links.99",
    "robot.links.-1",
    "robot.links.-99",
    "robot.links.²",
    "robot.links.٣",
    "robot.links.0.x",
    "gains.delta.x",
    "sim.t_max.0",
    "obstacles.ellipses.0.center",
    "obstacles.random.seed",
    "x" * 300,
    " gains.delta ",
    "=",
    "initial.theta.1e3",
    "robot.links.00",
    "robot.links.+1",
]
DOTTED = st.one_of(
    st.sampled_from([".".join(map(str, p)) for p in PATHS]), st.sampled_from(_ODD_KEYS), st.text(max_size=12)
)
_ODD_VALUE_TEXT = [
    "",
    ".nan",
    ".inf",
    "1e400",
    "1" + "0" * 5000,
    "[1, 2",
    "{a: 1}",
    "&a [*a]",
    "*a",
    "!!python/name:os.system",
    "null",
    "~",
    "'0.5'",
    '"\\x00"',
    "- 1",
    "a: b",
    "[" * 100,
    "0x1F",
    "0o17",
    "1_000",
    "+1",
    "-0",
    "2001-12-14",
    "!!binary aGk=",
    "? a",
]


def _flow(value) -> str:
    text = yaml.safe_dump(value, default_flow_style=True, width=10**6)
    return text.replace("\n...\n", "").strip()


OVERRIDES = st.builds(
    lambda key, value: f"{key}={value}",
    DOTTED,
    st.one_of(
        VALUES.map(_flow),
        st.sampled_from(_ODD_VALUE_TEXT),
        st.sampled_from(["100", "0.5", "3", "[0.8, 0.8, 0.8]", "route", "car", "ideal", "true"]),
        st.text(max_size=30),
    ),
) | st.text(max_size=40)


# ---------------------------------------------------------------- the property
def _address_space() -> int | None:
    """This process's virtual memory size [bytes] (Linux), else None."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            line = next(line for line in fh if line.startswith("VmSize:"))
    except (OSError, StopIteration):
        return None
    return int(line.split()[1]) * 1024


@pytest.fixture(scope="module", autouse=True)
def bounded_process():
    """The planner's bound lowered to FUZZ_CELLS; and, while these tests run, this process may
    map only GUARD_BYTES more than it has (a loader that allocated before checking fails with a
    MemoryError, which the property reports, instead of taking the machine's memory)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(planner, "MAX_CELLS", FUZZ_CELLS)
        load_scenario(CONFIGS / "paper_guided.yaml")  # imports and compiled kernels out of the peaks
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        size = _address_space()
        if size is not None:
            limit = size + GUARD_BYTES if hard == resource.RLIM_INFINITY else min(hard, size + GUARD_BYTES)
            resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
        try:
            yield
        finally:
            resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _names_a_key(exc: ConfigError, own: tuple[str, ...]) -> bool:
    """The message starts with a config path (its first part a top-level key), or one of ``own``
    (the file, the --set text); an unknown key is named whatever it is."""
    head = str(exc).split(": ", 1)[0]
    if isinstance(exc, UnknownKeyError) or any(head.startswith(text) for text in own):
        return True
    return re.split(r"[.\[]", head, maxsplit=1)[0] in TOP_KEYS | {"scenario"}


def loads_or_refuses(call, *own: str) -> None:
    """``call()`` returns, or raises a one-line ConfigError naming a key, with no RuntimeWarning;
    the peak allocation of either stays under PEAK_BYTES. Any other exception (a warning
    included) fails the test (Hypothesis reports it)."""
    tracemalloc.start()
    try:
        with warnings.catch_warnings():  # a warning would print lines around the one-line error
            warnings.simplefilter("error", RuntimeWarning)
            call()
        event("loaded")
    except ConfigError as exc:
        message = str(exc)
        event(f"refused: {type(exc).__name__}")
        assert message and "\n" not in message and "\r" not in message, repr(message)
        assert _names_a_key(exc, own), f"names no key: {message}"
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < PEAK_BYTES, f"{peak / 2**20:.1f} MiB"


def _with(base: dict, **changes) -> dict:
    config = copy.deepcopy(base)
    for dotted, value in changes.items():
        _put(config, tuple(int(p) if p.isdigit() else p for p in dotted.split("__")), value)
    return config


_GUIDED = BASES[2 + [p.name for p in sorted(CONFIGS.glob("*.yaml"))].index("paper_guided.yaml")]


@FUZZ
@given(mutated_configs())
@example(_with(_GUIDED, guidance__grid=0.001))  # the inputs of the bounds (tests/test_bounds.py)
@example(_with(_GUIDED, guidance__spacing=1e-6))
@example(_with(_GUIDED, workspace__width=1e5, workspace__height=1e5))
@example(_with(_SMALL, sim__t_max=1e300))
@example(_with(_SMALL, obstacles__ellipses=[_ITEMS[("obstacles", "ellipses", 0)]] * 1001))
@example(_with(_SMALL, gains__delta=10**400))  # what the fuzzer found
@example(_with(_SMALL, mujoco__control_every=-(10**400)))
@example(_with(_SMALL, obstacles__random__margin=10**400))
@example(_with(_SMALL, gains={"\n": None}))
@example(_with(_SMALL, robot__clearance__eps3=1.7976931348623157e308))
def test_a_mutated_config_loads_or_is_one_line_naming_a_key(config):
    loads_or_refuses(lambda: load_scenario(config))


@FUZZ
@given(RAW_TEXT)
@example("sim: {t_max: \x1f}")  # what the fuzzer found
@example("sim: {t_max: 1" + "0" * 5000 + "}")
@example("initial: {ee: 2001-13-45}")
@example("sim: {t_max: !!float x}")
def test_any_yaml_text_loads_or_is_one_line_naming_a_key(text):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "fuzz.yaml"
        path.write_text(text, encoding="utf-8")
        loads_or_refuses(lambda: load_scenario(path), str(path))


@FUZZ
@given(st.lists(OVERRIDES, min_size=1, max_size=3), st.sampled_from(BASES[:3]))
@example(["robot.links.²=1"], _SMALL)  # what the fuzzer found
@example(["robot.links.\n=1"], _SMALL)
@example(["gains\n.delta=[1"], _SMALL)
@example(["gains.delta=\x1f"], _SMALL)
def test_any_set_override_loads_or_is_one_line_naming_a_key(texts, base):
    def apply():
        overrides = [parse_override(text) for text in texts]
        load_scenario(base, overrides=overrides)

    loads_or_refuses(apply, "--set ", *(repr(t.partition("=")[0].strip())[:57] for t in texts))
