"""The module map of the design page, generated from the package tree and its module docstrings.

Each module is listed with the first sentence of its docstring, grouped by subpackage (the
subpackage's own docstring heads its group), so the map follows the tree without a table to keep
in sync.

    python tools/gen_module_map.py     # print the map as Markdown

As an MkDocs hook (``hooks:`` in mkdocs.yml) it replaces the marker line in docs/design.md.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path
from typing import Any

PACKAGE = Path(__file__).resolve().parent.parent / "mm_mujoco"
MARKER = "<!-- module-map -->"
PAGE = "design.md"
# Groups in the order of the import layers (lowest first); a group not named here comes last.
ORDER = (
    "",
    "lbcs",
    "robot_models",
    "guidance",
    "config",
    "runs",
    "ode",
    "sim",
    "sim/platforms",
    "report",
    "render",
    "fidelity",
    "batch",
    "tune",
    "envs",
    "cli",
)
LONG = 160  # characters of a summary before it is cut at its first colon
# a full stop that ends a sentence (not "Sec. V", "Figs. 2", "e.g. x")
_SENTENCE_END = (
    r"(?<=\.)(?<!Sec\.)(?<!Figs\.)(?<!Fig\.)(?<!eqs\.)(?<!eq\.)(?<!e\.g\.)(?<!i\.e\.)\s+(?=[A-Z`])"
)


def modules(package: Path = PACKAGE) -> list[Path]:
    """Every module file of the package, relative to it."""
    return sorted(p.relative_to(package) for p in package.rglob("*.py") if "__pycache__" not in p.parts)


def docstring(path: Path) -> str | None:
    return ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))


def summary(text: str) -> str:
    """The first sentence of a docstring's first paragraph, with Sphinx roles as plain code."""
    first = " ".join(text.split("\n\n", 1)[0].split())
    first = re.sub(r":\w+:`~?([\w.]+)`", lambda m: f"`{m.group(1).rsplit('.', 1)[-1]}`", first)
    first = re.sub(r"``([^`]+)``", r"`\1`", first)
    first = re.sub(r"\s*\(issues? [\d, ]+\)", "", first)
    sentence = re.split(_SENTENCE_END, first, maxsplit=1)[0]
    if len(sentence) > LONG and ": " in sentence[40:]:  # a long first sentence: its head
        sentence = sentence[: sentence.index(": ", 40)] + "."
    return sentence


def _group(rel: Path) -> str:
    return rel.parent.as_posix() if rel.parent.as_posix() != "." else ""


def generate(package: Path = PACKAGE) -> str:
    groups: dict[str, list[Path]] = {}
    for rel in modules(package):
        groups.setdefault(_group(rel), []).append(rel)
    rank = {name: i for i, name in enumerate(ORDER)}
    out = []
    for name in sorted(groups, key=lambda g: (rank.get(g, len(ORDER)), g)):
        init = package / name / "__init__.py"
        title = f"`mm_mujoco/{name}/`" if name else "top level (`mm_mujoco/`)"
        out += [f"### {title}", ""]
        if name and init.exists() and docstring(init):
            out += [summary(docstring(init)), ""]
        out += ["| module | what it holds |", "|---|---|"]
        for rel in groups[name]:
            if rel.name == "__init__.py" and name:
                continue
            text = docstring(package / rel)
            out.append(f"| `{rel.as_posix()}` | {summary(text) if text else '(no docstring)'} |")
        out.append("")
    return "\n".join(out)


def on_page_markdown(markdown: str, page: Any, **_: Any) -> str:
    """MkDocs hook: fill the marker of the design page."""
    if page.file.src_uri != PAGE:
        return markdown
    if MARKER not in markdown:
        raise ValueError(f"docs/{PAGE}: the marker {MARKER} is missing")
    return markdown.replace(MARKER, generate())


if __name__ == "__main__":
    sys.stdout.write(generate(Path(sys.argv[1]) if len(sys.argv) > 1 else PACKAGE))
