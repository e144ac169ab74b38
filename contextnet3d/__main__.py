"""``python -m contextnet3d``: the ``contextnet3d`` command (``torchrun -m contextnet3d
train ...`` runs training in several processes)."""

import sys

from contextnet3d.cli import main

sys.exit(main())
