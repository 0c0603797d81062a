"""Provenance: versions, git commit, Python, platform and command line in every summary."""

import ast
import json
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import mm_mujoco as mm
from mm_mujoco import api
from mm_mujoco.runs.provenance import DEPENDENCIES, provenance

ROOT = Path(__file__).resolve().parents[2]


def _check(record):
    assert record["mm_mujoco"] == mm.__version__
    assert record["dependencies"] == {name: metadata.version(name) for name in DEPENDENCIES}
    assert record["python"] == ".".join(map(str, sys.version_info[:3]))
    assert record["platform"] and isinstance(record["command"], list)


def test_provenance_names_versions_commit_and_command():
    record = provenance(["mm-mujoco", "run"])
    _check(record)
    assert record["command"] == ["mm-mujoco", "run"]
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:  # a checkout (CI clones one)
        assert record["git"]["commit"] == head.stdout.strip()


def test_summary_json_records_provenance(tmp_path):
    api.execute(mm.load_scenario({"sim": {"t_max": 0.2}}), tmp_path, figures=False)
    _check(json.loads((tmp_path / "summary.json").read_text())["provenance"])


@pytest.mark.slow
def test_fidelity_json_records_provenance(tmp_path):
    from mm_mujoco.fidelity.compare import compare

    compare(mm.load_scenario({"sim": {"t_max": 3.0}}), tmp_path, platforms=("ideal",), resync_count=3)
    _check(json.loads((tmp_path / "fidelity.json").read_text())["provenance"])


def test_version_flag_prints_the_versions():
    result = subprocess.run([sys.executable, "-m", "mm_mujoco", "--version"], capture_output=True, text=True)
    assert result.returncode == 0
    assert result.stdout.startswith(f"mm-mujoco {mm.__version__} (mujoco {metadata.version('mujoco')}")


def test_library_code_does_not_print():
    """Library modules log (``logging``); only the CLI writes to the terminal."""
    offenders = []
    for path in sorted((ROOT / "mm_mujoco").rglob("*.py")):
        if "cli" in path.relative_to(ROOT / "mm_mujoco").parts or path.name == "__main__.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "print":
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not offenders, offenders


def test_the_machine_fingerprint_names_cpu_and_libraries():
    from mm_mujoco.runs.provenance import machine_fingerprint

    fingerprint = machine_fingerprint()
    assert {"cpu", "cpu_flags_sha256", "machine", "python", *DEPENDENCIES} <= set(fingerprint)
    assert fingerprint["numpy"] == metadata.version("numpy") and len(fingerprint["cpu_flags_sha256"]) == 16
