"""``python -m mm_mujoco`` runs the ``mm-mujoco`` command."""

import sys

from mm_mujoco.cli import main

sys.exit(main())
