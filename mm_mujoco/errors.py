"""Typed errors. Every message is one line that names the field and the problem."""


class MmError(Exception):
    """Root of every error mm_mujoco raises on purpose."""


class ConfigError(MmError, ValueError):
    """A scenario or batch configuration is invalid (the CLI exits with status 2)."""


class UnknownKeyError(ConfigError):
    """A configuration key that the schema does not know."""


class DomainError(ConfigError):
    """The initial state lies outside the Lyapunov domain D(L) (an avoidance function <= 0)."""


class PlacementError(ConfigError):
    """The random obstacle generator could not place a layout within its attempt budget."""


class RenderError(MmError):
    """Offscreen rendering or video encoding failed (bad option, or no GL context)."""


class RunDirError(MmError):
    """An output folder cannot take this run (in use, an existing file, not a run folder, read-only,
    a name too long), or a run folder's file cannot be read back (missing, truncated, torn)."""
