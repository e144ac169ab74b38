"""A `contextnet3d` command starts without importing torch: building the parser
(which lists the shipped training configs) must not load the training loop, or
every `prepare`, `--version` and argument error waits seconds for torch."""

from __future__ import annotations

import subprocess
import sys


def test_building_the_command_parser_does_not_import_torch() -> None:
    probe = "import sys; from contextnet3d.cli import build_parser; build_parser(); print('torch' in sys.modules)"
    shown = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert shown.stdout.strip() == "False", shown.stderr
