"""A finished run in memory and on disk: :class:`~mm_mujoco.runs.results.Run`, run folders as
transactions, provenance, progress reporting."""
