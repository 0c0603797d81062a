"""The README and the documentation site say what the code does: the site builds strictly (no
broken link or anchor), its generated pages cover every config key and module, the outputs page
names every file, array and key a run writes, and the README's test command is what CI runs."""

import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.config import load as config
from mm_mujoco.config.bounds import MAX_RANDOM_OBSTACLES

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"


def _tool(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def reference():
    tool = _tool("gen_config_reference")
    return tool, tool.generate()


def _bash_blocks(text: str) -> list[str]:
    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S)]


def test_the_readme_gives_two_commands_and_ci_runs_the_second_verbatim():
    blocks = _bash_blocks(README.read_text(encoding="utf-8"))
    assert len(blocks) == 2 and all("\n" not in b for b in blocks)
    main_job, tests = blocks
    assert "pip install ." in main_job and "mm-mujoco run --backend mujoco --video" in main_job
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line and line[0] not in "#"]
    assert ci[-1] == tests
    assert "'.[test,docs]'" in tests and tests.endswith("python -m pytest")


def test_the_readme_stays_short_and_its_links_resolve():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 150
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [link for link in links if "://" not in link]
    assert local, "the README links into the docs"
    missing = [link for link in local if not (ROOT / link).exists()]
    assert missing == []


def _default_leaves(value, prefix=""):
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _default_leaves(item, f"{prefix}.{key}" if prefix else key)
    else:
        yield prefix, value


def test_the_configuration_reference_lists_every_default_with_its_value(reference):
    tool, page = reference
    rows = {line.split("|")[1].strip(" `"): line for line in page.splitlines() if line.startswith("| `")}
    defaults = dict(_default_leaves(config.default_scenario_dict()))
    for kind, item in (("ellipses", config.ELLIPSE_ITEM), ("rods", config.ROD_ITEM)):
        defaults.update(_default_leaves(item, f"obstacles.{kind}[]"))
    defaults.update({f"obstacles.random.{k}": v for k, v in config.RANDOM_DEFAULTS.items()})
    defaults.pop("obstacles.ellipses"), defaults.pop("obstacles.rods")  # empty lists: their items above
    assert set(defaults) - set(rows) == set()
    for key, value in defaults.items():
        if isinstance(value, (int, float, str)) and not isinstance(value, bool):
            shown = f"{value:.6g}" if isinstance(value, float) else str(value)
            assert f"`{shown}`" in rows[key].split("|")[2], key


def test_every_config_key_has_a_unit_and_a_meaning(reference):
    tool, page = reference
    described = set(tool.descriptions())
    allowed = set(tool.leaves())
    assert allowed - described == set(), "add these keys to tools/config_keys.yaml"
    assert described - allowed == set(), "tools/config_keys.yaml describes keys the loader refuses"
    assert tool.UNDOCUMENTED not in page


def test_the_allowed_column_quotes_the_validators(reference):
    tool, page = reference
    rows = {
        line.split("|")[1].strip(" `"): line.split("|")[4].strip()
        for line in page.splitlines()
        if line.startswith("| `")
    }
    assert rows["sim.stall_dwell"] == ">= 0"
    assert rows["sim.t_max"] == "> 0; at most 5000000 samples of sim.output_dt"
    assert "(0, π/2)" in rows["robot.limits.phi_max"]
    assert rows["sim.method"] == "one of LSODA, BDF, Radau"
    assert f"<= {MAX_RANDOM_OBSTACLES}" in rows["obstacles.random.ellipses"]
    assert rows["initial.ee"] == "2 values"
    numeric = [k for k, v in _default_leaves(config.default_scenario_dict()) if isinstance(v, (int, float))]
    assert [k for k in numeric if not rows[k]] == []


def test_every_module_has_a_docstring_for_the_design_page():
    tool = _tool("gen_module_map")
    undocumented = [str(p) for p in tool.modules() if not tool.docstring(tool.PACKAGE / p)]
    assert undocumented == []
    assert "(no docstring)" not in tool.generate()


def _run_files(folder: Path) -> set[str]:
    with np.load(folder / "trajectory.npz") as data:
        names = set(data.files)
    summary = json.loads((folder / "summary.json").read_text())
    return names | set(summary) | set(summary["provenance"]) | {p.name for p in folder.iterdir()}


def _documented(page: str) -> set[str]:
    return set(re.findall(r"`([\w.<>-]+)`", page))


@pytest.mark.parametrize(
    "config_name, backend, platform",
    [
        ("paper_3mm.yaml", "ode", None),
        ("paper_guided.yaml", "ode", None),
        pytest.param("paper_3mm.yaml", "mujoco", "wheeled", marks=pytest.mark.slow),
        pytest.param("paper_3mm.yaml", "mujoco", "ideal", marks=pytest.mark.slow),
    ],
)
def test_the_outputs_page_names_every_file_array_and_key_a_run_writes(
    tmp_path, config_name, backend, platform
):
    scenario = mm.load_scenario(config.bundled_config_path(config_name), overrides=[("sim.t_max", 0.1)])
    api.execute(scenario, tmp_path / "run", backend=backend, platform=platform, figures=False)
    written = _run_files(tmp_path / "run")
    assert written - _documented((DOCS / "outputs.md").read_text(encoding="utf-8")) == set()


def test_the_site_builds_strictly(tmp_path):
    pytest.importorskip("material", reason="the docs extra is not installed: pip install '.[docs]'")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    command = [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml")]
    done = subprocess.run(
        [*command, "-d", str(tmp_path)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    reference_page = (tmp_path / "configuration" / "index.html").read_text(encoding="utf-8")
    assert "guidance.pull" in reference_page and "config-reference" not in reference_page
    design_page = (tmp_path / "design" / "index.html").read_text(encoding="utf-8")
    assert "scenario.py" in design_page and "module-map" not in design_page


def _pages() -> dict[str, str]:
    pages = {p.name: p.read_text(encoding="utf-8") for p in DOCS.glob("*.md")}
    return {**pages, "README.md": README.read_text(encoding="utf-8")}


def _resolves(dotted: str) -> bool:
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            target = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for name in parts[cut:]:
            if not hasattr(target, name):
                return False
            target = getattr(target, name)
        return True
    return False


def test_every_python_name_and_package_path_the_docs_give_exists():
    names = {
        (page, m) for page, text in _pages().items() for m in re.findall(r"`(mm_mujoco(?:\.\w+)+)", text)
    }
    assert sorted(n for n in names if not _resolves(n[1])) == []
    paths = {(page, m) for page, text in _pages().items() for m in re.findall(r"`(mm_mujoco/[\w/.]*)`", text)}
    assert sorted(p for p in paths if not (ROOT / p[1]).exists()) == []
