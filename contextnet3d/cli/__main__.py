"""``python -m contextnet3d.cli``: the same as the ``contextnet3d`` command."""

import sys

from contextnet3d.cli import main

sys.exit(main())
