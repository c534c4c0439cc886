"""``dexgrip hw``: check without an IMU saying what it moves, jog limits, one-line errors."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from dexgrip.backends.can import postures, safety
from dexgrip.backends.can.testing import ThreadGuard, sim_rig, unique_channel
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


def _serve(*flags: str) -> int:
    argv = ["hw", "sim-controller", "--interface", "virtual", "--channel", unique_channel()]
    with ThreadGuard():
        return main([*argv, *flags, "--duration", "0.05"])


def test_sim_controller_runs_the_mujoco_physics(capsys: pytest.CaptureFixture[str]) -> None:
    assert _serve() == 0
    assert "lock-step" in capsys.readouterr().out


def test_sim_controller_serves_on_a_virtual_channel(capsys: pytest.CaptureFixture[str]) -> None:
    assert _serve("--physics", "toy") == 0
    assert "simulated controller on virtual:" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["hw", "sim-controller", "--channel", "x"])  # --interface is required


def test_decode_prints_frames(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "s.blf"
    with ThreadGuard(), sim_rig(backend={"record": log}) as (_, be):
        be.reset("rest")
    assert main(["hw", "decode", str(log), "--limit", "3"]) == 0
    out = capsys.readouterr().out
    assert out.strip().endswith("frames") and "0x" in out


def test_table_commands_print_and_write_the_generated_tables(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["hw", "postures"]) == 0
    assert capsys.readouterr().out.strip() == postures.markdown_table(postures.model_postures())
    assert main(["hw", "fault-table"]) == 0
    assert capsys.readouterr().out.strip() == safety.markdown_table()
    doc = tmp_path / "doc.md"
    doc.write_text(f"a\n{safety.TABLE_BEGIN}\nold\n{safety.TABLE_END}\nb\n", encoding="utf-8")
    assert main(["hw", "fault-table", "--write", str(doc)]) == 0
    assert doc.read_text(encoding="utf-8") == f"a\n{safety.markdown_table()}\nb\n"
