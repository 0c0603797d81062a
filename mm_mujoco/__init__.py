"""mm_mujoco: Lyapunov-based control of an n-link nonholonomic mobile manipulator, ideal and in MuJoCo."""

import os as _os

# MuJoCo reads MUJOCO_GL once, at its first import: choose headless EGL unless the user chose.
_os.environ.setdefault("MUJOCO_GL", "egl")

from .config import load_scenario, save_scenario  # noqa: E402
from .errors import ConfigError, DomainError, MmError, PlacementError, RenderError  # noqa: E402
from .results import Run, load_run  # noqa: E402
from .scenario import Scenario  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "DomainError",
    "MmError",
    "PlacementError",
    "RenderError",
    "Run",
    "Scenario",
    "load_run",
    "load_scenario",
    "save_scenario",
]
