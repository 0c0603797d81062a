"""mm_mujoco: Lyapunov-based control of an n-link nonholonomic mobile manipulator, ideal and in MuJoCo."""

import os as _os

# MuJoCo reads MUJOCO_GL once, at its first import: choose headless EGL unless the user chose.
# A value MuJoCo does not know makes `import mujoco` (and dm_control's) fail, which must not matter
# to a run without video: both are then imported under EGL and the user's value put back, so the
# renderer refuses it when, and only when, a video is asked for (render._gl_order).
_GL_KNOWN = ("egl", "osmesa", "glfw", "glx", "disable", "disabled", "off", "false", "0", "")
_gl = _os.environ.setdefault("MUJOCO_GL", "egl")
if _gl.strip().lower() not in _GL_KNOWN:
    _os.environ["MUJOCO_GL"] = "egl"
    try:
        import dm_control.mujoco  # noqa: F401
        import mujoco  # noqa: F401
    finally:
        _os.environ["MUJOCO_GL"] = _gl

from mm_mujoco.api import load_run  # noqa: E402
from mm_mujoco.config.load import load_scenario, save_scenario  # noqa: E402
from mm_mujoco.errors import ConfigError, DomainError, MmError, PlacementError, RenderError  # noqa: E402
from mm_mujoco.runs.results import Run  # noqa: E402
from mm_mujoco.scenario import Scenario  # noqa: E402

__version__ = "0.2.0"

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
