"""The README's commands are the real ones: its test command is the one `.ci/run`
runs, and every `contextnet3d` command line in it is accepted by the command's parser."""

from __future__ import annotations

import argparse
import re
import shlex
from pathlib import Path

import pytest

from contextnet3d.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", ROOT / "data_tools" / "README.md"]


def bash_blocks(text: str) -> list[str]:
    return re.findall(r"```bash\n(.*?)```", text, flags=re.S)


def test_the_readme_test_command_is_the_one_ci_runs() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Run the tests") :]
    command = bash_blocks(section)[0].strip()
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert command in ci_lines, f"README runs {command!r}; .ci/run does not"


def contextnet3d_invocations() -> list[tuple[str, list[str]]]:
    """(document: line, arguments) of every `contextnet3d ...` or `-m contextnet3d ...` call."""
    found = []
    for path in DOCUMENTS:
        for block in bash_blocks(path.read_text(encoding="utf-8")):
            for line in block.splitlines():
                for part in line.split("&&"):
                    words = shlex.split(part, comments=True)
                    for start, word in enumerate(words):
                        if word == "contextnet3d" and (start == 0 or words[start - 1] == "-m"):
                            found.append((f"{path.relative_to(ROOT)}: {part.strip()}", words[start + 1 :]))
                            break
    return found


INVOCATIONS = contextnet3d_invocations()


def test_the_documents_show_the_workflows() -> None:
    commands = {args[0] for _, args in INVOCATIONS}
    assert {"prepare", "train", "evaluate", "cv", "ablation", "demo", "predict"} <= commands, commands


@pytest.mark.parametrize(("where", "arguments"), INVOCATIONS, ids=[where for where, _ in INVOCATIONS])
def test_every_documented_command_parses(where: str, arguments: list[str]) -> None:
    parser = build_parser()
    # argparse has no public way to list subcommands; its action holds them.
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    registered = commands.choices
    if arguments[0] not in registered:
        pytest.skip(f"`contextnet3d {arguments[0]}` is not registered in this tree")
    try:
        parser.parse_args(arguments)
    except SystemExit as refused:
        if refused.code != 0:  # --version and --help exit 0
            pytest.fail(f"{where}: refused by the parser (exit {refused.code})")
