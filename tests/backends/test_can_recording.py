"""Record a session in BLF / ASC, decode it, and replay it against a fresh simulated controller."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import can
import numpy as np
import pytest

from dexgrip.backends.can import SimulatedController
from dexgrip.backends.can.protocol import FINGER_COMMAND_IDS, FrameId
from dexgrip.backends.can.recording import SessionRecorder, read_session, replay
from dexgrip.backends.can.testing import ThreadGuard, ToyGripper, sim_rig, unique_channel
from dexgrip.constants import N_ACTORS

pytestmark = pytest.mark.timeout(30)


@pytest.fixture(autouse=True)
def no_thread_left() -> Iterator[None]:
    with ThreadGuard():
        yield


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_record_decode_and_replay(tmp_path: Path, suffix: str) -> None:
    log = tmp_path / f"session{suffix}"
    with sim_rig(backend={"record": log}) as (ctl, be):
        s = be.reset("grasp", seed=4)
        for i in range(6):
            be.command(s.actor_targets + 0.03 * np.cos(i + np.arange(N_ACTORS)))
            s = be.advance()
        final, ticks = s.actor_positions, ctl.ticks
    rows = read_session(log)
    names = {r.name for r in rows}
    assert {"FingerCommand1", "FingerFeedback4", "ControllerStatus", "PcHeartbeat"} <= names
    assert {"ImuQuat", "ResetRequest", "ControllerHeartbeat"} <= names
    assert all(not r.is_rx for r in rows if r.frame_id in FINGER_COMMAND_IDS)
    assert all(r.is_rx for r in rows if r.frame_id == FrameId.CONTROLLER_STATUS)
    commands = [r for r in rows if r.frame_id == FrameId.FINGER_COMMAND_1]
    assert len({r.signals["Counter"] for r in commands}) >= 7  # activate + 6 cycles
    times = [r.timestamp for r in rows]
    # tx (main thread) and rx (receive thread) are written as they happen: nearly sorted
    assert 0 <= max(times) - min(times) < 60.0

    # replay the PC's side against a fresh controller: the same physics comes out
    channel = unique_channel()
    toy = ToyGripper()
    with (
        SimulatedController(toy, interface="virtual", channel=channel) as fresh,
        can.Bus(interface="virtual", channel=channel) as bus,
    ):
        sent = replay(log, bus, direction="tx")
        assert sent == sum(not r.is_rx for r in rows)
        assert fresh.wait_until(lambda c: c.ticks == ticks, timeout=5.0)
        reading = fresh.reading()
        assert reading is not None
        np.testing.assert_allclose(reading.actor_positions, final, atol=1e-4)


def test_bad_log_names_and_directions(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="session logs are"):
        SessionRecorder(tmp_path / "x.csv")
    log = tmp_path / "empty.asc"
    SessionRecorder(log).stop()
    assert read_session(log) == []
    with pytest.raises(ValueError, match="direction"):
        replay(log, None, direction="up")  # type: ignore[arg-type]
