"""Every ``dexgrip`` command has ``--help``; the console script runs."""

from __future__ import annotations

import subprocess
import sys

import pytest

from dexgrip.cli.main import main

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
