"""Many runs from one YAML: the spec, the workers (process pool or Dask), the table and its page."""

from mm_mujoco.batch.runner import read_rows, run_batch

__all__ = ["read_rows", "run_batch"]
