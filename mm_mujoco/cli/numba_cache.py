"""The package's numba disk cache: where its files are, and clearing it.

Numba keys a cached kernel by its own source file only, so a cache compiled before an edit of a
function it calls (a platform's or robot model's hook) stays in use: ``mm-mujoco cache clear``
removes it, and the next run compiles afresh.

Numba writes the files of a module ``d/m.py`` into the first of these that works:
``$NUMBA_CACHE_DIR/<sub>``, ``d/__pycache__``, the user-wide numba cache ``<cache>/<sub>``, with
``<sub>`` its name for the folder ``d`` (:meth:`numba.core.caching._CacheLocator.get_suitable_cache_subpath`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mm_mujoco

PACKAGE = Path(mm_mujoco.__file__).resolve().parent
SUFFIXES = (".nbi", ".nbc")  # numba's index and data files


@dataclass(frozen=True)
class CacheFolder:
    """One folder holding cache files of the package."""

    path: Path
    files: tuple[Path, ...]
    size: int  # bytes of the files when found


def candidate_folders(package: Path | None = None) -> list[Path]:
    """Every folder where numba may keep the cache of a module of ``package`` (default: this one)."""
    from numba.core import config
    from numba.core.caching import _CacheLocator
    from numba.misc.appdirs import AppDirs

    roots = [Path(AppDirs(appname="numba", appauthor=False).user_cache_dir)]
    user_dir = vars(config).get("CACHE_DIR")  # NUMBA_CACHE_DIR, as numba read it
    if user_dir:
        roots.insert(0, Path(user_dir))
    folders = []
    for source_dir in sorted({p.parent for p in (package or PACKAGE).rglob("*.py")}):
        folders.append(source_dir / "__pycache__")
        subpath = _CacheLocator.get_suitable_cache_subpath(str(source_dir / "module.py"))
        folders.extend(root / subpath for root in roots)
    return folders


def cache_folders(package: Path | None = None) -> list[CacheFolder]:
    """The folders that hold cache files of ``package`` now, with their files."""
    found = []
    for folder in candidate_folders(package):
        files = tuple(sorted(f for f in folder.glob("*") if f.suffix in SUFFIXES and f.is_file()))
        if files:
            found.append(CacheFolder(folder, files, sum(f.stat().st_size for f in files)))
    return found


def clear(package: Path | None = None) -> list[CacheFolder]:
    """Remove every cache file of ``package``; return what was removed."""
    folders = cache_folders(package)
    for folder in folders:
        for f in folder.files:
            f.unlink(missing_ok=True)  # another process may clear at the same time
    return folders


def describe(folders: list[CacheFolder]) -> str:
    """One line per folder (files, kB, path) and a total."""
    lines = [f"{len(f.files):5d} files {f.size / 1e3:9.1f} kB  {f.path}" for f in folders]
    files = sum(len(f.files) for f in folders)
    total = sum(f.size for f in folders)
    lines.append(f"{files:5d} files {total / 1e3:9.1f} kB  in {len(folders)} folder(s)")
    return "\n".join(lines)
