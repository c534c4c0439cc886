"""The PC side's safety state machine and the fault table of the CAN contract (one source).

:class:`SafetyMachine` is the one place that says whether :class:`~dexgrip.backends.can.CanBackend`
may command: every state change goes through :meth:`SafetyMachine.to`, which refuses a transition
the table :data:`TRANSITIONS` does not allow. :data:`FAULT_TABLE` says what every fault leads to
and how soon it is detected; ``docs/can_protocol.md`` carries it as generated text
(``dexgrip hw fault-table``), a test keeps the two equal and the fault-injection
soak test drives every row.
"""

from __future__ import annotations

import enum
import threading
from dataclasses import dataclass

from dexgrip.backends.base import HardwareError
from dexgrip.backends.can.protocol import EStopSource, PcState


class Safety(enum.Enum):
    """What the PC may do now."""

    CONFIGURED = "configured"  # connected, reading, not commanding
    ACTIVE = "active"  # commanding
    HOLD = "hold"  # after an error: Mode=HOLD sent, commands refused until activate()/reset()
    ESTOP = "estop"  # an emergency stop is latched: everything refused until released
    CLOSED = "closed"  # bus shut down


#: Allowed transitions (a state may always stay itself).
TRANSITIONS: dict[Safety, frozenset[Safety]] = {
    Safety.CONFIGURED: frozenset({Safety.ACTIVE, Safety.HOLD, Safety.ESTOP, Safety.CLOSED}),
    Safety.ACTIVE: frozenset({Safety.CONFIGURED, Safety.HOLD, Safety.ESTOP, Safety.CLOSED}),
    Safety.HOLD: frozenset({Safety.CONFIGURED, Safety.ACTIVE, Safety.ESTOP, Safety.CLOSED}),
    Safety.ESTOP: frozenset({Safety.CLOSED}),  # leaving a stop: only release()
    Safety.CLOSED: frozenset(),
}


class StopLatched(HardwareError):
    """An emergency stop is latched: nothing but its release or ``close()`` may happen."""


class SafetyMachine:
    """The PC's safety state, its reason and the source of a latched stop. Thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.state = Safety.CONFIGURED
        self.reason: str | None = None
        self.stop_source: EStopSource = EStopSource.NONE

    def to(
        self, new: Safety, reason: str | None = None, source: EStopSource = EStopSource.NONE
    ) -> Safety:
        """Enter ``new`` (``reason`` says why, ``source`` who stopped); returns the old state.

        Entering ESTOP from ESTOP keeps the first reason and source. Raises ``RuntimeError``
        for a transition :data:`TRANSITIONS` does not allow (a bug, never a hardware fault).
        """
        with self._lock:
            old = self.state
            if new is old:
                if new is Safety.HOLD and reason is not None:
                    self.reason = reason
                return old
            if old is Safety.ESTOP and new is not Safety.CLOSED:
                # the receive thread latched a stop between the caller's check and this call
                raise StopLatched(
                    f"emergency stop latched ({self.reason}); release it with "
                    "reset_emergency_stop() before anything else"
                )
            if new not in TRANSITIONS[old]:
                raise RuntimeError(f"safety: {old.name} -> {new.name} is not allowed")
            self.state = new
            self.reason = reason
            self.stop_source = source if new is Safety.ESTOP else EStopSource.NONE
            return old

    def release(self) -> None:
        """Leave a latched stop for CONFIGURED (only ``reset_emergency_stop`` calls this)."""
        with self._lock:
            if self.state is Safety.ESTOP:
                self.state = Safety.CONFIGURED
                self.reason = None
                self.stop_source = EStopSource.NONE

    def hold(self, reason: str) -> Safety | None:
        """Enter HOLD unless a stop is latched or the backend is closed, atomically; returns
        the old state, or None when it stayed in ESTOP or CLOSED."""
        with self._lock:
            old = self.state
            if old in (Safety.ESTOP, Safety.CLOSED):
                return None
            self.state = Safety.HOLD
            self.reason = reason
            self.stop_source = EStopSource.NONE
            return old

    @property
    def heartbeat_state(self) -> PcState:
        """``PcHeartbeat.State`` for this state (ESTOP only for the PC's own stop)."""
        s = self.state
        if s is Safety.ACTIVE:
            return PcState.ACTIVE
        if s is Safety.ESTOP:
            return PcState.ESTOP if self.stop_source is EStopSource.PC else PcState.HOLD
        if s is Safety.HOLD:
            return PcState.HOLD
        if s is Safety.CLOSED:
            return PcState.STOPPING
        return PcState.CONFIGURED


@dataclass(frozen=True)
class FaultCase:
    """One row of the fault table."""

    key: str  # name used by the soak test's injector
    fault: str  # what goes wrong
    detected_by: str  # the check that sees it, and how soon (defaults of CanBackendConfig)
    outcome: str  # what the PC and the controller do
    error: str | None = None  # regex the HardwareError's message matches; None: no error


#: Every fault the contract names, its detection and its safe outcome. "Hold" = the PC sends
#: Mode=HOLD (the controller keeps the targets in force) and refuses commands until activate()
#: or reset(); the HardwareError's message names the fault.
FAULT_TABLE: tuple[FaultCase, ...] = (
    FaultCase(
        "feedback_drop",
        "feedback frame lost",
        "finger frame missing from the completing burst; next burst (<= 20 ms)",
        "recovery: the next burst completes the cycle, same physics",
    ),
    FaultCase(
        "command_drop",
        "command frame lost",
        "status echoes n, finger f does not; next burst",
        "recovery: finger f's frame re-sent (`retransmit` = 3 per cycle)",
    ),
    FaultCase(
        "command_lost_always",
        "command frames of a finger always lost",
        "more than `retransmit` (3) re-sends",
        "HardwareError `FingerCommandf frames are lost`, hold",
        r"FingerCommand\d frames are lost",
    ),
    FaultCase(
        "feedback_lost_always",
        "feedback frames of a finger always lost",
        "no frame of finger f in `retransmit` + 1 (4) bursts",
        "HardwareError `FingerFeedbackf frames are lost`, hold",
        r"feedback frames of finger \d are lost",
    ),
    FaultCase(
        "duplicate",
        "frames duplicated",
        "same status twice without finger frames between",
        "ignored (`stats['duplicate_status']`)",
    ),
    FaultCase(
        "silent",
        "controller silent",
        "no ControllerStatus for `feedback_timeout` (0.5 s)",
        "HardwareError `feedback stale`, hold; reset() recovers",
        r"feedback stale",
    ),
    FaultCase(
        "no_echo",
        "controller stops echoing the counter",
        "CounterEcho != n for `echo_timeout` (0.5 s)",
        "HardwareError `stopped echoing the command counter`, hold",
        r"stopped echoing the command counter",
    ),
    FaultCase(
        "pressure_low",
        "supply pressure low (Faults.PRESSURE_LOW)",
        "next ControllerStatus (<= 20 ms at 50 Hz)",
        (
            "controller FAULT (valves closed, holding); HardwareError `controller fault: "
            "PRESSURE_LOW`, hold"
        ),
        r"controller fault: PRESSURE_LOW",
    ),
    FaultCase(
        "ir_sensor",
        "IR height sensor failed (Faults.IR_SENSOR)",
        "next ControllerStatus",
        "controller FAULT; `ball_height` NaN; HardwareError `controller fault: IR_SENSOR`, hold",
        r"controller fault: IR_SENSOR",
    ),
    FaultCase(
        "internal",
        "PLC program fault (Faults.INTERNAL)",
        "next ControllerStatus",
        "controller FAULT until restarted; HardwareError `controller fault: INTERNAL`, hold",
        r"controller fault: INTERNAL",
    ),
    FaultCase(
        "encoder",
        "implausible encoder (Status.ENCODER_FAULT)",
        "next FingerFeedback",
        "controller FAULT; HardwareError `encoder fault on finger f`, hold",
        r"encoder fault on finger \d",
    ),
    FaultCase(
        "operator_stop",
        "operator presses the stop button",
        "EmergencyStop frame (Source=OPERATOR), or status ESTOP",
        "ESTOP on both sides, HardwareError `emergency stop from the operator ... is latched`; "
        "only a local reset at the controller releases it",
        r"emergency stop .*(operator|OPERATOR)",
    ),
    FaultCase(
        "pc_stop",
        "PC emergency stop, first frame lost",
        (
            "status ESTOP expected within `estop_retry` (0.05 s); re-sent up to "
            "`estop_confirm_timeout` (0.5 s); PcHeartbeat State=ESTOP every 0.1 s"
        ),
        "ESTOP confirmed; HardwareError `emergency stop not confirmed` if it never is",
    ),
    FaultCase(
        "reboot",
        "controller reboots while connected",
        (
            "ControllerHeartbeat.BootId changes, or status BOOT/READY or echo 0 while active, "
            "then the next heartbeat (<= 0.1 s)"
        ),
        "HardwareError `controller rebooted`, hold; activate() or reset() re-activates",
        r"controller (rebooted|left ACTIVE)",
    ),
    FaultCase(
        "version_change",
        "controller restarts with another protocol major version",
        "ControllerHeartbeat version (<= 0.1 s)",
        "HardwareError `controller speaks CAN protocol`, hold; refused until reconnected",
        r"(restarted as CAN protocol|speaks CAN protocol|left ACTIVE)",
    ),
    FaultCase(
        "partial_set",
        "send error in the middle of a command set",
        "`can.CanError` from bus.send",
        "HardwareError `command set n incomplete`, hold (some fingers got the new target)",
        r"command set \d+ (incomplete|not sent)",
    ),
    FaultCase(
        "rate",
        "command far from the targets in force, or many commands in one cycle",
        "per control cycle, before sending",
        (
            "limited: each target moves <= `max_step` (0.5 rad) per cycle; sets beyond one per "
            "`min_command_interval` (0.02 s) deferred"
        ),
    ),
    FaultCase(
        "imu_stale",
        "IMU stale (Bluetooth link or battery)",
        "newest sample older than `imu_timeout` (0.5 s) at a reading",
        "HardwareError `IMU stale`, hold; with `require_imu=False` the orientation reads NaN",
        r"IMU stale",
    ),
    FaultCase(
        "pc_silent",
        "PC stops commanding or hangs while ACTIVE",
        (
            "controller: no command for `command_timeout` (5 s) / no PC heartbeat for "
            "`heartbeat_timeout` (1 s)"
        ),
        (
            "controller HOLD + COMMAND_WATCHDOG / HEARTBEAT_WATCHDOG; PC HardwareError `controller "
            "is in HOLD`, hold; activate() clears it"
        ),
        r"controller is in HOLD",
    ),
    FaultCase(
        "bus_error",
        "bus error in the receive thread",
        "python-can Notifier -> on_error",
        "HardwareError `bus error in the receive thread` (latched; recreate the backend)",
        r"bus error in the receive thread",
    ),
    FaultCase(
        "interrupt",
        "Ctrl-C (KeyboardInterrupt) inside advance()",
        "immediately",
        "hold, then the KeyboardInterrupt propagates",
        r"KeyboardInterrupt",
    ),
)

#: Markers around the generated table in docs/can_protocol.md.
TABLE_BEGIN = "<!-- fault table: generated by dexgrip hw fault-table -->"
TABLE_END = "<!-- end fault table -->"


def markdown_table() -> str:
    """:data:`FAULT_TABLE` as the Markdown table of ``docs/can_protocol.md``."""
    rows = ["| fault | detected by, time to detect | outcome |", "| --- | --- | --- |"]
    rows += [f"| {c.fault} | {c.detected_by} | {c.outcome} |" for c in FAULT_TABLE]
    return "\n".join([TABLE_BEGIN, *rows, TABLE_END])
