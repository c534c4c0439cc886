"""``dexgrip hw``: check without an IMU saying what it moves, jog limits, one-line errors."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from dexgrip.backends.can.testing import ThreadGuard
from dexgrip.cli.main import main


def test_check_runs_without_an_imu_and_says_what_it_moves(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with ThreadGuard():
        assert main(["hw", "check", "--sim", "--no-imu"]) == 0
    out = capsys.readouterr().out.splitlines()
    plan = next(i for i, ln in enumerate(out) if ln.startswith("will move: reset to 'rest'"))
    assert plan < next(i for i, ln in enumerate(out) if ln.startswith("height"))
    assert "IMU: none" in out and out[-1] == "check ok"


def test_jog_beyond_its_limit_is_refused(cli_error: Callable[[list[str]], str]) -> None:
    line = cli_error(["hw", "jog", "--sim", "--finger", "1", "--actor", "bend", "--deg", "1000"])
    assert "--deg 1000 is beyond the jog limit of +-10 deg" in line


def test_missing_imu_port_is_one_line(cli_error: Callable[[list[str]], str]) -> None:
    with ThreadGuard():
        line = cli_error(["hw", "check", "--sim", "--imu-serial", "/dev/dexgrip-missing"])
    assert "cannot open the IMU serial port '/dev/dexgrip-missing'" in line and "--no-imu" in line


def test_conformance_needs_a_bus(cli_error: Callable[[list[str]], str]) -> None:
    assert "--interface and --channel" in cli_error(["hw", "conformance"])
