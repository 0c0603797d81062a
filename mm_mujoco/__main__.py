"""``python -m mm_mujoco`` runs the ``mm-mujoco`` command."""

import sys

from .cli import main

sys.exit(main())
