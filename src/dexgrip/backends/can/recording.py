"""Record and replay CAN sessions in python-can's BLF (``.blf``) and ASC (``.asc``) log formats.

``CanBackend(record="run.blf")`` writes every frame it sends (``is_rx=False``) and receives
(``is_rx=True``) through a :class:`SessionRecorder`. Afterwards:

* :func:`read_session` decodes a log with the contract's DBC into :class:`LoggedFrame` rows
  (ID, name, direction, signals) for debugging a hardware run;
* :func:`replay` re-sends a log's frames onto a bus (optionally only one direction, optionally
  with the original timing via ``can.MessageSync``), e.g. to feed the PC-side frames of a
  hardware run to a :class:`~dexgrip.backends.can.simulated_controller.SimulatedController`;
* ``dexgrip hw decode LOG`` prints the decoded log.
"""

from __future__ import annotations

import copy
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import can
from can.io.generic import MessageWriter

from dexgrip.backends.can.protocol import FRAME_NAMES, Codec, FrameId, ProtocolError

#: Log formats supported for sessions (suffix -> python-can writer).
FORMATS = (".blf", ".asc")


def _check_suffix(path: Path) -> None:
    if path.suffix.lower() not in FORMATS:
        raise ValueError(f"session logs are {FORMATS}, got {path.name!r}")


class SessionRecorder:
    """Thread-safe writer of frames to a BLF or ASC file (``can.BLFWriter`` / ``can.ASCWriter``)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        _check_suffix(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer: MessageWriter | None = can.Logger(str(self.path))
        self._lock = threading.Lock()
        self._last_time = 0.0
        self.count = 0

    def record(self, msg: can.Message, *, is_rx: bool, channel: str | int | None = None) -> None:
        """Write one frame (a copy, marked rx/tx)."""
        frame = copy.copy(msg)
        frame.is_rx = is_rx
        if not frame.timestamp:  # a frame built for sending carries no time yet
            frame.timestamp = time.time()
        if channel is not None:
            frame.channel = channel if isinstance(channel, int) else 0
        with self._lock:
            # The receive thread and the sender log a few microseconds out of order; ASC stores
            # times relative to the first frame and writes an earlier one as an absolute time,
            # so the log is kept monotonic.
            frame.timestamp = max(frame.timestamp, self._last_time)
            self._last_time = frame.timestamp
            if self._writer is not None:
                self._writer.on_message_received(frame)
                self.count += 1

    def stop(self) -> None:
        """Flush and close the file. Idempotent."""
        with self._lock:
            if self._writer is not None:
                self._writer.stop()
                self._writer = None


@dataclass(frozen=True)
class LoggedFrame:
    """One frame of a session log, decoded."""

    timestamp: float  # s, as logged
    frame_id: int
    name: str  # DBC name, or "unknown" / "malformed"
    is_rx: bool  # True: received by the PC (from the controller)
    signals: dict[str, float]
    data: bytes


def iter_log(path: str | Path) -> Iterator[can.Message]:
    """The raw frames of a BLF/ASC log (``can.LogReader``)."""
    path = Path(path)
    _check_suffix(path)
    reader = can.LogReader(str(path))
    try:
        yield from reader
    finally:
        reader.stop()


def read_session(path: str | Path, codec: Codec | None = None) -> list[LoggedFrame]:
    """Decode every frame of a session log with the contract's DBC."""
    codec = codec or Codec()
    rows: list[LoggedFrame] = []
    for msg in iter_log(path):
        if msg.is_error_frame:
            continue
        try:
            frame = codec.decode(msg)
            name, signals = FRAME_NAMES[frame.frame_id], frame.signals
        except ProtocolError as exc:
            name, signals = ("malformed" if "bytes" in str(exc) else "unknown"), {}
        rows.append(
            LoggedFrame(
                float(msg.timestamp),
                msg.arbitration_id,
                name,
                bool(msg.is_rx),
                signals,
                bytes(msg.data),
            )
        )
    return rows


def replay(
    path: str | Path,
    bus: can.BusABC,
    *,
    direction: str = "tx",
    realtime: bool = False,
    skip_heartbeats: bool = False,
) -> int:
    """Send a log's frames onto ``bus``; returns the number sent.

    ``direction``: ``"tx"`` = the frames the PC sent, ``"rx"`` = those it received, ``"all"``.
    ``realtime`` keeps the logged gaps (``can.MessageSync``), else as fast as possible.
    """
    if direction not in ("tx", "rx", "all"):
        raise ValueError(f"direction must be 'tx', 'rx' or 'all', got {direction!r}")
    path = Path(path)
    _check_suffix(path)
    reader = can.LogReader(str(path))
    frames = can.MessageSync(reader, timestamps=True, skip=60.0) if realtime else reader
    sent = 0
    try:
        for msg in frames:
            if msg.is_error_frame:
                continue
            if (direction == "tx" and msg.is_rx) or (direction == "rx" and not msg.is_rx):
                continue
            if skip_heartbeats and msg.arbitration_id in (
                FrameId.PC_HEARTBEAT,
                FrameId.CONTROLLER_HEARTBEAT,
            ):
                continue
            out = can.Message(
                arbitration_id=msg.arbitration_id,
                data=bytes(msg.data),
                is_extended_id=msg.is_extended_id,
                dlc=msg.dlc,
            )
            bus.send(out, timeout=0.1)
            sent += 1
    finally:
        reader.stop()
    return sent
