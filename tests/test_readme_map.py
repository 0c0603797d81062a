"""The README's module map names every module of the package (and no module that is gone)."""

import re
from pathlib import Path

import mm_mujoco

PACKAGE = Path(mm_mujoco.__file__).parent
README = PACKAGE.parent / "README.md"


def _tree() -> set[str]:
    names = set()
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).with_suffix("")
        if rel.parts[0] == "__pycache__" or rel.name == "__init__" and len(rel.parts) == 1:
            continue
        names.add(rel.parts[0] if len(rel.parts) > 1 else rel.name)  # a subpackage counts once
    return names


def _outside_parentheses(text: str) -> str:
    out, depth = [], 0
    for char in text:
        depth += char == "("
        if depth == 0:
            out.append(char)
        depth -= char == ")" and depth > 0
    return "".join(out)


def _mapped() -> set[str]:
    """The backticked names of the table's module column, leaving out (descriptions)."""
    text = README.read_text(encoding="utf-8")
    section = text.split("### Module map", 1)[1].split("\n#", 1)[0]
    cells = [line.split("|")[2] for line in section.splitlines() if line.startswith("| ") and "`" in line]
    return {
        name.rstrip("/")
        for cell in cells
        for name in re.findall(r"`([a-z_]+/?)`", _outside_parentheses(cell))
    }


def test_the_module_map_matches_the_tree():
    tree, mapped = _tree(), _mapped()
    assert tree - mapped == set(), "modules missing from the README module map"
    assert mapped - tree == set(), "mapped modules that do not exist"


def _subpackage_entries() -> dict[str, str]:
    """``pkg/`` → the text of its parentheses in the map (where the table lists its modules)."""
    text = README.read_text(encoding="utf-8").split("### Module map", 1)[1].split("\n#", 1)[0]
    return {m.group(1): m.group(2) for m in re.finditer(r"`([a-z_]+)/` \(((?:[^()]|\([^()]*\))*)\)", text)}


def test_the_map_names_every_module_of_a_subpackage():
    entries = _subpackage_entries()
    for package in sorted(p.parent.name for p in PACKAGE.glob("*/__init__.py")):
        named = set(re.findall(r"`([a-z_]+)`", entries.get(package, "")))
        modules = {p.stem for p in (PACKAGE / package).glob("*.py") if p.stem != "__init__"}
        assert modules - named == set(), f"{package}/: modules missing from the README module map"
