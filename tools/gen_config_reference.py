"""The configuration reference, generated from the config loader so that it cannot drift.

Every key comes from the loader's schema of allowed keys, every default from its defaults, and the
"allowed" column from its validators: each key is given a few bad values and the one-line
refusals naming that key are quoted. Only the unit and the meaning are written by hand, in
``tools/config_keys.yaml`` (a key missing there is listed as undocumented, and a test fails).

    python tools/gen_config_reference.py     # print the reference as Markdown

As an MkDocs hook (``hooks:`` in mkdocs.yml) it replaces the marker line in docs/configuration.md.
"""

from __future__ import annotations

import copy
import re
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import yaml

from mm_mujoco.config import load as config
from mm_mujoco.errors import ConfigError
from mm_mujoco.robot_models import get_model

MARKER = "<!-- config-reference -->"
PAGE = "configuration.md"
KEYS_FILE = Path(__file__).with_name("config_keys.yaml")
UNDOCUMENTED = "(undocumented: add it to tools/config_keys.yaml)"

# The smallest scenario in which a key is read, for keys the defaults leave out.
_CAR = {"robot": {"model": "car"}, "initial": {"omega": [0.05, 0.05, 0.05]}}
_CONTEXTS: dict[str, dict[str, Any]] = {
    "obstacles.ellipses[]": {"obstacles": {"ellipses": [{"center": [25, 25], "axes": [2, 1], "angle": 0.0}]}},
    "obstacles.rods[]": {"obstacles": {"rods": [{"start": [30, 10], "end": [33, 12]}]}},
    "obstacles.random": {"obstacles": {"random": {}}},
    "initial.phi": _CAR,
    "initial.gear": _CAR,
}
_BAD_NUMBERS = (-1, 0, 0.5, 1e9, float("inf"))
_TOO_LONG = [1e9] * 7  # longer than any list a default scenario takes
_INT_TOO_BIG = 2**63


def leaves(schema: Mapping[str, Any] | None = None, prefix: str = "") -> Iterator[str]:
    """Dotted paths of every allowed key; the keys of a list's items as ``list[].key``."""
    for key, sub in (config._SCHEMA if schema is None else schema).items():
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(sub, dict):
            yield from leaves(sub, path)
        elif isinstance(sub, list):
            yield from leaves(sub[0], path + "[]")
        else:
            yield path


def _context(path: str) -> dict[str, Any]:
    return next((copy.deepcopy(c) for prefix, c in _CONTEXTS.items() if path.startswith(prefix)), {})


def _lookup(tree: Any, path: str) -> Any:
    node = tree
    for part in path.split("."):
        if part.endswith("[]"):
            node = node.get(part[:-2]) or []
            node = node[0] if node else {}
        elif isinstance(node, Mapping) and part in node:
            node = node[part]
        else:
            return None
    return node


def default_of(path: str) -> Any:
    """The value a scenario gets when it leaves the key out (None: required, or no default)."""
    defaults = config.default_scenario_dict()
    if path.startswith("initial.") and path.split(".")[1] in get_model("car").initial_extras:
        return get_model("car").initial_extras[path.split(".")[1]]
    template_keys = {"obstacles.ellipses[]": config.ELLIPSE_ITEM, "obstacles.rods[]": config.ROD_ITEM}
    for prefix, item in template_keys.items():
        if path.startswith(prefix):
            return item.get(path.rsplit(".", 1)[1])
    found = _lookup(defaults, path)
    return found if found is not None else _lookup(config._TEMPLATES, path)


def _refusal(path: str, value: Any) -> str | None:
    """The validator's message about ``path`` itself for ``value`` (None: accepted, or another key's)."""
    try:
        config.load_scenario(_context(path), overrides=[(path.replace("[]", ".0"), value)])
    except ConfigError as error:
        where, _, text = str(error).partition(": ")
        if re.sub(r"\[\d+\]", "", where) != path.replace("[]", ""):
            return None  # a rule across keys (workspace size, the initial domain): told in prose
        return re.sub(r", got .*$", "", text)
    return None


_RULES = (  # a refusal → the rule it enforces (None: a bare type error, which the default shows)
    (r"^must be (.+)$", r"\1"),
    (r"^.* is not one of (.+)$", r"one of \1"),
    (r"^.* is outside (.+)$", r"inside \1"),
    (r"^.* is too (\w+) for (.+)$", r"not too \1 for \2"),
    (r"^expected an integer$", "integer"),
    (r"^expected a number (.+)$", r"\1"),
    (r"^expected (a scalar or \d+ values.*)$", r"\1"),
    (r"^expected (\d+ values.*)$", r"\1"),
    (r"^expected (a|an|true)\b.*$", None),
    (r"^.* samples of (sim\.output_dt) .* at most (\d+) .*$", r"at most \2 samples of \1"),
    (r"^.* physics steps of (mujoco\.timestep) .* at most (\S+) .*$", r"at most \2 steps of \1"),
    (r"^.* cells; the route planner takes at most (\d+) .*$", r"at most \1 planner cells"),
    (r"^.* waypoints; a route has at most (\d+) .*$", r"at most \1 waypoints"),
    (r"^\d+ (\w+); a scenario has at most (\d+)$", r"at most \2 \1"),
)


def _phrase(text: str) -> str | None:
    for pattern, replacement in _RULES:
        if re.match(pattern, text):
            return None if replacement is None else re.sub(pattern, replacement, text)
    return text


def _probes(value: Any) -> list[Any]:
    if isinstance(value, str):
        return ["?"]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return []
    return [*_BAD_NUMBERS, _INT_TOO_BIG] if isinstance(value, int) else list(_BAD_NUMBERS)


def allowed(path: str) -> str:
    """What the validators accept for ``path``, in their own words (a list: its length, its items)."""
    value = default_of(path)
    if value is None:
        value = _lookup(_context(path), path)
    if isinstance(value, list) and value:
        bad = [[*value, value[-1]]] + [[probe, *value[1:]] for probe in _probes(value[0])]
    elif isinstance(value, list):
        bad = []
    else:
        bad = _probes(value)
        if bad and not isinstance(value, str):
            bad.append(_TOO_LONG)  # a scalar that may also be a list (gains, γ, σ) says its length
    rules: list[str] = []
    for probe in bad:
        text = _refusal(path, probe)
        phrase = _phrase(text) if text else None
        if phrase and phrase not in rules:
            rules.append(phrase)
    if len(rules) > 1 and "finite" in rules:
        rules.remove("finite")  # implied by any bound
    return "; ".join(rules)


def _show(path: str, value: Any) -> str:
    if value is None:
        return "required" if "[]" in path else "none"
    if isinstance(value, float):
        return f"`{value:.6g}`"
    if isinstance(value, list):
        return "`[" + ", ".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in value) + "]`"
    return f"`{value}`"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def descriptions() -> dict[str, dict[str, str]]:
    """The hand-written unit and meaning of each key (tools/config_keys.yaml)."""
    return yaml.safe_load(KEYS_FILE.read_text(encoding="utf-8"))


def generate() -> str:
    """The reference as Markdown: one table per top-level block, then the defaults as YAML."""
    docs = descriptions()
    blocks: dict[str, list[str]] = {}
    for path in leaves():
        entry = docs.get(path) or {}
        unit = entry.get("unit", "")
        meaning = entry.get("meaning", UNDOCUMENTED)
        cells = (f"`{path}`", _show(path, default_of(path)), unit, _cell(allowed(path)), _cell(meaning))
        row = "| " + " | ".join(cells) + " |"
        blocks.setdefault(path.split(".")[0], []).append(row)
    out = []
    for block, rows in blocks.items():
        out += [f"### `{block}`", "", "| key | default | unit | allowed | meaning |", "|---|---|---|---|---|"]
        out += [*rows, ""]
    dump = yaml.safe_dump(config.default_scenario_dict(), sort_keys=False, default_flow_style=None, width=88)
    out += ["### The defaults as YAML", "", "```yaml", dump.rstrip(), "```", ""]
    return "\n".join(out)


def on_page_markdown(markdown: str, page: Any, **_: Any) -> str:
    """MkDocs hook: fill the marker of the configuration page."""
    if page.file.src_uri != PAGE:
        return markdown
    if MARKER not in markdown:
        raise ValueError(f"docs/{PAGE}: the marker {MARKER} is missing")
    return markdown.replace(MARKER, generate())


if __name__ == "__main__":
    sys.stdout.write(generate())
