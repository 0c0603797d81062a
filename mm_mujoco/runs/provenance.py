"""Where an output came from: package and dependency versions, git commit, Python, platform, command.

Every ``summary.json``, ``fidelity.json`` and batch ``summary.json`` carries :func:`provenance` under the
key ``provenance``, so a result read months later says which code and which libraries made it.
"""

from __future__ import annotations

import functools
import hashlib
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

# Distribution names (as pip knows them) of the libraries whose versions change results.
DEPENDENCIES = ("mujoco", "dm-control", "numpy", "scipy", "numba")


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def dependency_versions() -> dict[str, str | None]:
    """Installed versions of :data:`DEPENDENCIES` (None for one that is missing)."""
    return {name: _version(name) for name in DEPENDENCIES}


def _cpu() -> tuple[str, str]:
    """The CPU's model name and its feature flags (Linux: /proc/cpuinfo; elsewhere
    ``platform.processor()`` and no flags)."""
    model, flags = platform.processor(), ""
    try:
        info = Path("/proc/cpuinfo").read_text(errors="replace").splitlines()
    except OSError:
        info = []
    for line in info:
        key, _, value = line.partition(":")
        if key.strip() == "model name" and value.strip():
            model = value.strip()
        elif key.strip() in ("flags", "Features") and not flags:
            flags = " ".join(sorted(value.split()))
    return model, flags


@functools.cache
def machine_fingerprint() -> dict[str, str | None]:
    """What decides the last bits of a float result besides the code: CPU model and the hash of its
    feature flags (SIMD paths: AVX2, AVX-512, ...), architecture, Python and :data:`DEPENDENCIES`.
    Two machines with the same fingerprint give bit-identical runs; others may differ in rounding."""
    model, flags = _cpu()
    return {
        "cpu": model,
        "cpu_flags_sha256": hashlib.sha256(flags.encode()).hexdigest()[:16],
        "machine": platform.machine(),
        "python": platform.python_version(),
        **dependency_versions(),
    }


def package_version() -> str:
    """The mm_mujoco version (``mm_mujoco.__version__``, the one pyproject reads)."""
    from mm_mujoco import __version__

    return __version__


@functools.cache
def git_commit(start: Path | None = None) -> dict[str, Any] | None:
    """``{"commit": sha, "dirty": bool}`` of the checkout holding this package, None when it is not
    run from a git checkout (an installed wheel) or git is missing."""
    here = start or Path(__file__).resolve().parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(here), *args], capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()

    try:
        top = Path(git("rev-parse", "--show-toplevel"))
        if not (top / "mm_mujoco" / "runs" / "provenance.py").exists():  # a repo around a site-packages copy
            return None
        return {"commit": git("rev-parse", "HEAD"), "dirty": bool(git("status", "--porcelain", "-uno"))}
    except (OSError, subprocess.SubprocessError):
        return None


def provenance(argv: list[str] | None = None) -> dict[str, Any]:
    """Package version, dependency versions, git commit (None outside a checkout), Python, platform
    and command line (``sys.argv`` unless given)."""
    return {
        "mm_mujoco": package_version(),
        "dependencies": dependency_versions(),
        "git": git_commit(),
        "python": platform.python_version(),
        "implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "command": list(sys.argv if argv is None else argv),
    }
