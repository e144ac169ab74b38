"""One version, kept in the workspace Cargo.toml, reported by the package and
by the ``contextnet3d`` command."""

from __future__ import annotations

from pathlib import Path

import pytest

import contextnet3d
from contextnet3d.cli import main

tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from Python 3.11")

CARGO_TOML = Path(__file__).resolve().parents[1] / "Cargo.toml"


def workspace_version() -> str:
    with CARGO_TOML.open("rb") as file:
        return str(tomllib.load(file)["workspace"]["package"]["version"])


def test_the_package_version_is_the_workspace_version() -> None:
    assert contextnet3d.__version__ == workspace_version()


def test_the_command_prints_its_name_and_the_workspace_version(capsys) -> None:
    with pytest.raises(SystemExit) as stop:  # argparse's version action exits
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"contextnet3d {workspace_version()}"

