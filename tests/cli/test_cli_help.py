"""Every ``dexgrip`` command has ``--help``; the console script runs."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from dexgrip.cli.main import build_parser, main

COMMANDS = [
    [],
    ["run"],
    ["train-skill"],
    ["train-skills"],
    ["train-orient"],
    ["evaluate"],
    ["render"],
    ["plot"],
    ["sweep"],
    ["reproduce"],
    ["robustness"],
    ["record"],
    ["hw"],
    ["hw", "check"],
    ["hw", "jog"],
    ["hw", "run"],
    ["hw", "sim-controller"],
    ["hw", "conformance"],
    ["hw", "decode"],
    ["hw", "postures"],
    ["hw", "fault-table"],
]


@pytest.mark.parametrize("cmd", COMMANDS, ids=lambda c: " ".join(c) or "dexgrip")
def test_help(cmd: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([*cmd, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: dexgrip")


def test_console_script_version() -> None:
    res = subprocess.run(
        [sys.executable, "-m", "dexgrip.cli.main", "--version"], capture_output=True, text=True
    )
    assert res.returncode == 0 and res.stdout.startswith("dexgrip ")


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_command_has_help_a_row_and_a_section_in_the_cli_docs() -> None:
    commands = _subcommands(build_parser())
    hw = sorted(_subcommands(commands["hw"]))
    assert sorted([c[1] for c in COMMANDS if c[:1] == ["hw"] and len(c) == 2]) == hw
    assert sorted(c[0] for c in COMMANDS if len(c) == 1) == sorted(commands)
    doc = (Path(__file__).resolve().parents[2] / "docs" / "cli.md").read_text(encoding="utf-8")
    rows = {line.split("`")[1].split()[0] for line in doc.splitlines() if line.startswith("| `")}
    sections = {
        line.split("`")[1].split()[1]
        for line in doc.splitlines()
        if line.startswith("## `dexgrip ")
    }
    missing = sorted(set(commands) - rows), sorted(set(commands) - sections)
    assert missing == ([], []), f"docs/cli.md lacks rows / sections for {missing}"
