"""libmujoco functions for numba kernels, called by symbol on the bindings' model/data pointers.

The symbols are resolved by name at link time (so the kernels can be disk-cached); :func:`load`
makes the very libmujoco the Python bindings loaded visible to the linker and must run before
the first call of a kernel that uses them (the control loop's module calls it on import).
Pointers are passed as integers (``MjModel._address``, ``MjData._address``).
"""

from __future__ import annotations

from pathlib import Path

from numba import types

mj_step1 = types.ExternalFunction("mj_step1", types.void(types.uint64, types.uint64))
mj_step2 = types.ExternalFunction("mj_step2", types.void(types.uint64, types.uint64))
mj_fullM = types.ExternalFunction("mj_fullM", types.void(*[types.uint64] * 3))

_loaded = False


def _libmujoco_path() -> str:
    """The libmujoco shared library the bindings link to (loading it again returns that one)."""
    import mujoco

    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(folder.glob(pattern))
        if found:
            return str(found[-1])
    raise ImportError(f"libmujoco not found beside the mujoco bindings in {folder}")


def load() -> None:
    """Load libmujoco into the process's symbol table for numba's linker (once)."""
    global _loaded
    if not _loaded:
        import llvmlite.binding as llvm

        llvm.load_library_permanently(_libmujoco_path())
        _loaded = True
