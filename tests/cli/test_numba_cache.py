"""``mm-mujoco cache``: the package's numba cache files are found where numba writes them
(beside the modules, or under NUMBA_CACHE_DIR) and removed, in a throwaway package."""

import os
import subprocess
import sys
from pathlib import Path

import numba.core.config
import pytest

from mm_mujoco.cli import main, numba_cache

KERNEL = "from numba import njit\n\n@njit(cache=True)\ndef one_more(x):\n    return x + 1\n"


def _compile(package: Path, cache_dir: Path | None = None) -> None:
    """Import the throwaway package's kernel in a fresh process and run it (numba writes its cache)."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    code = "from toy.sub.kern import one_more; assert one_more(1) == 2"
    subprocess.run([sys.executable, "-c", code], cwd=package.parent, env=env, check=True)


@pytest.fixture
def package(tmp_path):
    root = tmp_path / "toy"
    (root / "sub").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "sub" / "__init__.py").write_text("")
    (root / "sub" / "kern.py").write_text(KERNEL)
    return root


def _names(folders):
    return sorted(f.suffix for folder in folders for f in folder.files)


def test_finds_and_clears_the_files_beside_the_modules(package, monkeypatch):
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", "")
    _compile(package)
    folders = numba_cache.cache_folders(package)
    assert [f.path for f in folders] == [package / "sub" / "__pycache__"]
    assert _names(folders) == [".nbc", ".nbi"]
    assert _names(numba_cache.clear(package)) == [".nbc", ".nbi"]
    assert numba_cache.cache_folders(package) == []
    assert (package / "sub" / "kern.py").exists()  # only cache files go


def test_finds_and_clears_the_files_under_numba_cache_dir(package, tmp_path, monkeypatch):
    cache_dir = tmp_path / "numba-cache"
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", str(cache_dir))
    _compile(package, cache_dir)
    folders = numba_cache.cache_folders(package)
    assert len(folders) == 1 and folders[0].path.parent == cache_dir
    assert not list(package.rglob("*.nb?"))  # none beside the module
    numba_cache.clear(package)
    assert not list(cache_dir.rglob("*.nb?"))


def test_the_command_lists_then_clears(package, monkeypatch, capsys):
    monkeypatch.setattr(numba.core.config, "CACHE_DIR", "")
    monkeypatch.setattr(numba_cache, "PACKAGE", package)
    _compile(package)
    assert main(["cache"]) == 0
    listed = capsys.readouterr().out
    assert str(package / "sub" / "__pycache__") in listed and "2 files" in listed
    assert main(["cache", "clear"]) == 0
    assert "removed" in capsys.readouterr().out
    assert main(["cache", "info"]) == 0
    assert "0 files" in capsys.readouterr().out and numba_cache.cache_folders() == []
