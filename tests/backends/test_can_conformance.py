"""The conformance test for controller implementations: the simulated controller passes every
clause it can be judged on, a deliberately broken one fails the right clause, and the command
line reports per clause. Short controller watchdogs keep it to a few seconds."""

from __future__ import annotations

from collections.abc import Iterator

import can
import pytest

from dexgrip.backends.can import SimulatedController
from dexgrip.backends.can.conformance import Clause, report, run_conformance
from dexgrip.backends.can.testing import (
    EchoOnArrivalController,
    ThreadGuard,
    ToyGripper,
    unique_channel,
)
from dexgrip.cli.main import main

pytestmark = pytest.mark.timeout(60)
QUICK = {"command_timeout": 1.0, "heartbeat_timeout": 0.6}  # below the contract, above pauses


@pytest.fixture(autouse=True)
def no_thread_left() -> Iterator[None]:
    with ThreadGuard():
        yield


def judge(controller: type[SimulatedController], *, button: bool = True) -> list[Clause]:
    channel = unique_channel()
    with controller(ToyGripper(), interface="virtual", channel=channel, **QUICK) as ctl:

        def operator(instruction: str) -> None:
            if "press" in instruction:
                ctl.trigger_emergency_stop()
            else:
                ctl.reset_local_stop()

        with can.Bus(interface="virtual", channel=channel) as bus:
            return run_conformance(bus, operator=operator if button else None)


def test_simulated_controller_passes_every_clause() -> None:
    clauses = judge(SimulatedController)
    assert [c.key for c in clauses if c.passed is False] == [], report(clauses)
    keys = {c.key for c in clauses}
    assert {"reset-done", "boot-echo", "pc-stop", "operator-stop", "heartbeat-watchdog"} <= keys
    assert all(c.passed is True for c in clauses)  # nothing skipped with a button


def test_reset_echoed_on_arrival_fails_the_reset_done_clause() -> None:
    clauses = judge(EchoOnArrivalController, button=False)
    failed = {c.key: c for c in clauses if c.passed is False}
    assert set(failed) == {"reset-done"}, report(clauses)
    c = failed["reset-done"]
    assert "largest actor error" in c.detail
    assert any("ControllerStatus" in f for f in c.frames)  # the frames that show it
    assert any("FingerFeedback" in f for f in c.frames)
    assert {cl.key for cl in clauses if cl.passed is None} == {"operator-stop"}


def test_command_line_reports_per_clause(capsys: pytest.CaptureFixture[str]) -> None:
    channel = unique_channel()
    with SimulatedController(ToyGripper(), interface="virtual", channel=channel, **QUICK):
        code = main(["hw", "conformance", "--interface", "virtual", "--channel", channel])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "PASS reset-done" in out and "SKIP operator-stop" in out
    assert "0 failed" in out
