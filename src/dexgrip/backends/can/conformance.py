"""Conformance test for controller implementations of the CAN contract.

:func:`run_conformance` drives any controller on a bus (the CECX, a ``vcan``, python-can's
``virtual`` bus with the :class:`~dexgrip.backends.can.SimulatedController`) through a scripted
session straight on the wire, without :class:`~dexgrip.backends.can.CanBackend`, and judges every
clause of ``docs/can_protocol.md`` it can observe: pass, fail (with the frames that show it) or
skipped (with why). It only ever commands the posture targets of the contract, the measured
positions, or those plus at most :data:`PROBE_STEP`, all clipped to the contract's actor limits.

Command line: ``dexgrip hw conformance --interface socketcan --channel can0``.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import can
import numpy as np
from numpy.typing import NDArray

from dexgrip.backends.can.backend import DEFAULT_ACTOR_HIGH, DEFAULT_ACTOR_LOW
from dexgrip.backends.can.postures import model_postures
from dexgrip.backends.can.protocol import (
    CONTROLLER_TX_IDS,
    COUNTER_NONE,
    FINGER_COMMAND_IDS,
    FINGER_FEEDBACK_IDS,
    FRAME_NAMES,
    PROTOCOL_VERSION,
    Codec,
    ControllerState,
    Decoded,
    EStopAction,
    EStopReason,
    EStopSource,
    Fault,
    FrameId,
    Mode,
    PcState,
    ProtocolError,
)
from dexgrip.constants import ACTORS_PER_FINGER, N_ACTORS, N_FINGERS

#: The contract's timing (docs/can_protocol.md, "Timing and watchdogs"), seconds.
HEARTBEAT_PERIOD = 0.1
BOOT_MAX = 5.0
BURST_GAP_MAX = 0.1  # longest gap between ControllerStatus frames (>= 10 Hz; 50 Hz suggested)
STATE_CHANGE_MAX = 0.2  # a frame's effect shows in the status within this
COMMAND_TIMEOUT = 5.0
HEARTBEAT_TIMEOUT = 1.0
RESET_MAX = 10.0
RESET_TOLERANCE = 0.15  # rad, every actor at the echo of a reset (blocked by the ball allowed)
#: Largest move the conformance test commands away from what the gripper holds, rad.
PROBE_STEP = 0.02
_SLACK = 0.5


@dataclass
class Clause:
    """The verdict on one clause of the contract."""

    key: str
    title: str
    passed: bool | None = None  # None = skipped
    detail: str = ""
    frames: list[str] = field(default_factory=list)

    @property
    def verdict(self) -> str:
        """PASS, FAIL or SKIP."""
        return "SKIP" if self.passed is None else "PASS" if self.passed else "FAIL"


@dataclass
class _Rec:
    t: float
    frame: Decoded


class _Probe(can.Listener):
    """The PC side of the session: records every decoded frame, sends heartbeats."""

    def __init__(self, bus: can.BusABC, codec: Codec, control_period: float) -> None:
        self.bus = bus
        self.codec = codec
        self.control_period = control_period
        self.recs: list[_Rec] = []
        self.bad: list[str] = []
        self.cond = threading.Condition()
        self.hb_state: PcState | None = PcState.CONFIGURED  # None = heartbeat silent
        self._hb_counter = 0
        self._stop = threading.Event()
        self.counter = 0
        self.low = np.asarray(DEFAULT_ACTOR_LOW)
        self.high = np.asarray(DEFAULT_ACTOR_HIGH)
        self.notifier = can.Notifier(bus, [self], timeout=0.05)
        self._hb = threading.Thread(target=self._hb_loop, name="dexgrip-conformance-hb")
        self._hb.daemon = True
        self._hb.start()

    # receive
    def on_message_received(self, msg: can.Message) -> None:
        try:
            d = self.codec.decode(msg)
        except ProtocolError as exc:
            with self.cond:
                self.bad.append(str(exc))
            return
        with self.cond:
            self.recs.append(_Rec(time.monotonic(), d))
            self.cond.notify_all()

    def close(self) -> None:
        self._stop.set()
        self._hb.join(timeout=2.0)
        self.notifier.stop(timeout=2.0)

    # send
    def _hb_loop(self) -> None:
        while not self._stop.is_set():
            state = self.hb_state
            if state is not None:
                self.heartbeat(state)
            self._stop.wait(HEARTBEAT_PERIOD)

    def heartbeat(self, state: PcState) -> None:
        self.send(self.codec.pc_heartbeat(state, self._hb_counter, self.control_period))
        self._hb_counter = (self._hb_counter + 1) % 256

    def send(self, msg: can.Message) -> None:
        self.bus.send(msg, timeout=0.1)

    def next_counter(self, value: int | None = None) -> int:
        self.counter = value if value is not None else self.counter % 255 + 1
        return self.counter

    def command(
        self, targets: NDArray[np.float64], mode: Mode = Mode.POSITION, fault_reset: bool = False
    ) -> None:
        """One command set with the current counter; never outside the contract's limits."""
        t = np.clip(targets, self.low, self.high)
        for f in range(N_FINGERS):
            sl = slice(f * ACTORS_PER_FINGER, (f + 1) * ACTORS_PER_FINGER)
            self.send(self.codec.finger_command(f + 1, t[sl], self.counter, mode, fault_reset))

    # queries
    def mark(self) -> int:
        with self.cond:
            return len(self.recs)

    def wait(
        self, pred: Callable[[Decoded], bool], timeout: float, since: int | None = None
    ) -> tuple[int, _Rec] | None:
        """The first record from index ``since`` on that satisfies ``pred``, waiting."""
        i = self.mark() if since is None else since
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                while i < len(self.recs):
                    if pred(self.recs[i].frame):
                        return i, self.recs[i]
                    i += 1
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self.cond.wait(timeout=min(left, 0.02))

    def records(self, since: int = 0, fid: Iterable[int] | None = None) -> list[_Rec]:
        ids = None if fid is None else set(fid)
        with self.cond:
            return [r for r in self.recs[since:] if ids is None or r.frame.frame_id in ids]

    def last_status(self) -> Decoded | None:
        with self.cond:
            for r in reversed(self.recs):
                if r.frame.frame_id == FrameId.CONTROLLER_STATUS:
                    return r.frame
        return None

    def positions_before(self, index: int) -> NDArray[np.float64] | None:
        """The 12 positions of the last finger frames before record ``index``."""
        pos = np.full(N_ACTORS, np.nan)
        seen = set()
        with self.cond:
            for r in reversed(self.recs[:index]):
                fid = r.frame.frame_id
                if fid in FINGER_FEEDBACK_IDS and fid not in seen:
                    f = FINGER_FEEDBACK_IDS.index(fid)
                    s = r.frame.signals
                    pos[3 * f : 3 * f + 3] = (s["Position1"], s["Position2"], s["Position3"])
                    seen.add(fid)
                    if len(seen) == N_FINGERS:
                        return pos
        return None


def _fmt(r: _Rec, t0: float) -> str:
    s = r.frame.signals
    keys = {
        FrameId.CONTROLLER_STATUS: ("State", "Faults", "CounterEcho", "CommandAge", "StopSource"),
        FrameId.CONTROLLER_HEARTBEAT: ("State", "VersionMajor", "VersionMinor", "BootId"),
        FrameId.EMERGENCY_STOP: ("Action", "Source", "Reason"),
    }.get(r.frame.frame_id, tuple(s))
    body = " ".join(f"{k}={_val(k, s[k])}" for k in keys if k in s)
    return f"+{r.t - t0:7.3f} s {FRAME_NAMES[r.frame.frame_id]} {body}"


def _val(key: str, v: float) -> str:
    if key == "State":
        try:
            return ControllerState(int(v)).name
        except ValueError:
            return str(int(v))
    if key == "Faults":
        return "+".join(f.name for f in Fault if f.name and int(v) & f) or "0"
    if key == "StopSource":
        return EStopSource(int(v)).name if int(v) in EStopSource._value2member_map_ else str(v)
    return f"{v:g}"


def _is_status(pred: Callable[[dict[str, float]], bool]) -> Callable[[Decoded], bool]:
    return lambda d: d.frame_id == FrameId.CONTROLLER_STATUS and pred(d.signals)


def _state(*states: ControllerState) -> Callable[[Decoded], bool]:
    return _is_status(lambda s: int(s["State"]) in states)


class _Session:
    def __init__(self, probe: _Probe, operator: Callable[[str], None] | None) -> None:
        self.p = probe
        self.operator = operator
        self.t0 = time.monotonic()
        self.clauses: list[Clause] = []
        self.postures = {k: np.asarray(v) for k, v in model_postures().items()}

    def clause(self, key: str, title: str) -> Clause:
        c = Clause(key, title)
        self.clauses.append(c)
        return c

    def ok(self, c: Clause, passed: bool, detail: str, recs: Iterable[_Rec] = ()) -> bool:
        c.passed, c.detail = passed, detail
        c.frames = [_fmt(r, self.t0) for r in list(recs)[:8]]
        return passed

    def skip(self, c: Clause, why: str) -> None:
        c.passed, c.detail = None, why

    def statuses(self, since: int) -> list[_Rec]:
        return self.p.records(since, [FrameId.CONTROLLER_STATUS])

    # --- the script ---------------------------------------------------------------------
    def run(self) -> None:
        p = self.p
        c = self.clause(
            "heartbeat", "ControllerHeartbeat every 0.1 s, protocol major 2, BootId 1..65535"
        )
        m = p.mark()
        time.sleep(0.6)
        hbs = p.records(m, [FrameId.CONTROLLER_HEARTBEAT])
        gaps = np.diff([r.t for r in hbs]) if len(hbs) > 1 else np.array([np.inf])
        if not hbs:
            self.ok(c, False, "no ControllerHeartbeat within 0.6 s")
            return
        hb = hbs[-1].frame.signals
        good = (
            float(gaps.max()) <= HEARTBEAT_PERIOD * 1.5 + 0.02
            and int(hb["VersionMajor"]) == PROTOCOL_VERSION[0]
            and 1 <= int(hb["BootId"]) <= 65535
        )
        self.ok(c, good, f"{len(hbs)} heartbeats, longest gap {float(gaps.max()):.3f} s", hbs[-2:])
        if int(hb["VersionMajor"]) != PROTOCOL_VERSION[0]:
            return

        c = self.clause("boot", f"BOOT is left within {BOOT_MAX} s")
        hit = p.wait(
            lambda d: (
                d.frame_id in (FrameId.CONTROLLER_STATUS, FrameId.CONTROLLER_HEARTBEAT)
                and int(d.signals["State"]) != ControllerState.BOOT
            ),
            BOOT_MAX,
            since=0,
        )
        if not self.ok(
            c, hit is not None, "left BOOT" if hit else "still in BOOT", [hit[1]] if hit else []
        ):
            return

        c = self.clause("burst", "4 FingerFeedback then ControllerStatus, status at >= 10 Hz")
        m = p.mark()
        time.sleep(0.5)
        recs = p.records(m, [*FINGER_FEEDBACK_IDS, FrameId.CONTROLLER_STATUS])
        st = [r for r in recs if r.frame.frame_id == FrameId.CONTROLLER_STATUS]
        gap = max(np.diff([r.t for r in st]), default=np.inf) if len(st) > 1 else np.inf
        # judge whole bursts only: the window may open in the middle of one
        order_ok, started = True, False
        fingers: set[int] = set()
        for r in recs:
            if r.frame.frame_id == FrameId.CONTROLLER_STATUS:
                if started and len(fingers) != N_FINGERS:
                    order_ok = False
                fingers, started = set(), True
            else:
                fingers.add(r.frame.frame_id)
        self.ok(
            c,
            order_ok and gap <= BURST_GAP_MAX and len(st) >= 4,
            f"{len(st)} status frames in 0.5 s, longest gap {gap:.3f} s, "
            f"bursts complete: {order_ok}",
            recs[-5:],
        )

        c = self.clause("ids", "the controller sends only its own IDs, each with its DLC")
        others = [r for r in p.records(0) if r.frame.frame_id not in CONTROLLER_TX_IDS]
        with p.cond:
            bad = list(p.bad)
        self.ok(c, not others and not bad, f"foreign: {len(others)}, malformed: {bad[:2]}", others)

        c = self.clause("boot-echo", "echoes are 0 (none yet) until the first command after boot")
        st0 = p.last_status()
        echoes = [
            int(r.frame.signals["CounterEcho"])
            for r in p.records(0, [*FINGER_FEEDBACK_IDS, FrameId.CONTROLLER_STATUS])
        ]
        if st0 is not None and all(e == COUNTER_NONE for e in echoes):
            self.ok(c, True, "all echoes 0 before any command", self.statuses(0)[-1:])
        else:
            self.skip(
                c, "the controller has received commands since its boot; power-cycle it to check"
            )

        # --- reset ------------------------------------------------------------------------
        self.reset("rest")
        c = self.clause(
            "reset-done",
            "a reset's counter is echoed only once the posture is reached "
            f"(within {RESET_TOLERANCE} rad)",
        )
        counter = p.next_counter()
        m = p.mark()
        p.send(p.codec.reset_request("grasp", counter))
        hit = p.wait(_is_status(lambda s: int(s["CounterEcho"]) == counter), RESET_MAX, since=m)
        if hit is None:
            self.ok(
                c,
                False,
                f"reset counter {counter} not echoed within {RESET_MAX} s",
                self.statuses(m)[-3:],
            )
            return
        i, rec = hit
        pos = p.positions_before(i)
        err = np.inf if pos is None else float(np.nanmax(np.abs(pos - self.postures["grasp"])))
        state_ok = int(rec.frame.signals["State"]) == ControllerState.READY
        self.ok(
            c,
            err <= RESET_TOLERANCE and state_ok,
            f"at the first echo: state {_val('State', rec.frame.signals['State'])}, largest actor "
            f"error {err:.3f} rad (limit {RESET_TOLERANCE})",
            [
                *[
                    r
                    for r in p.records(max(0, i - 16))[: i - max(0, i - 16)]
                    if r.frame.frame_id in FINGER_FEEDBACK_IDS
                ][-4:],
                rec,
            ],
        )
        self.settle("grasp")

        # --- activation -------------------------------------------------------------------
        c = self.clause(
            "activation", "POSITION with FaultReset=1 -> ACTIVE, every finger echoes it"
        )
        if not self.activate(c):
            return

        c = self.clause("echo", "a new command counter is echoed by every finger and the status")
        held = self.postures["grasp"]
        counter = p.next_counter()
        m = p.mark()
        p.command(held + PROBE_STEP)
        got = self.wait_echo(counter, m, 1.0)
        self.ok(
            c,
            got,
            f"counter {counter} echoed" if got else f"counter {counter} not echoed",
            self.statuses(m)[:2],
        )

        c = self.clause(
            "command-age", "CommandAge grows while CounterEcho stays, restarts on a new counter"
        )
        time.sleep(0.3)
        ages = [
            float(r.frame.signals["CommandAge"])
            for r in self.statuses(m)
            if int(r.frame.signals["CounterEcho"]) == counter
        ]
        good = bool(ages) and all(b >= a for a, b in itertools.pairwise(ages)) and ages[0] <= 0.25
        self.ok(c, good, f"ages {ages[:3]} .. {ages[-1:] if ages else ''}", self.statuses(m)[:3])

        c = self.clause("rollover", "counters 254, 255, 1: each echoed (0 is never sent)")
        m = p.mark()
        fine = True
        for value in (254, 255, 1):
            p.next_counter(value)
            mi = p.mark()
            p.command(held)
            fine = fine and self.wait_echo(value, mi, 1.0)
        self.ok(
            c,
            fine,
            "254 -> 255 -> 1 echoed" if fine else "a counter was not echoed",
            self.statuses(m)[-2:],
        )

        c = self.clause("idle", "Mode=IDLE -> READY within 0.2 s")
        p.next_counter()
        m = p.mark()
        p.command(held, Mode.IDLE)
        hit = p.wait(_state(ControllerState.READY), STATE_CHANGE_MAX + _SLACK, since=m)
        self.ok(
            c,
            hit is not None,
            "READY" if hit else "not READY",
            [hit[1]] if hit else self.statuses(m)[-1:],
        )

        c = self.clause("ready-ignores-position", "READY ignores POSITION without FaultReset=1")
        p.next_counter()
        m = p.mark()
        p.command(held + PROBE_STEP)
        time.sleep(0.3)
        moved = [
            r for r in self.statuses(m) if int(r.frame.signals["State"]) != ControllerState.READY
        ]
        self.ok(
            c,
            not moved,
            "stayed READY" if not moved else "left READY",
            moved or self.statuses(m)[-1:],
        )

        c = self.clause("hold-mode", "Mode=HOLD -> READY, the targets in force stay")
        self.activate(None)
        p.next_counter()
        m = p.mark()
        p.command(held, Mode.HOLD)
        hit = p.wait(_state(ControllerState.READY), STATE_CHANGE_MAX + _SLACK, since=m)
        self.ok(
            c,
            hit is not None,
            "READY" if hit else "not READY",
            [hit[1]] if hit else self.statuses(m)[-1:],
        )

        # --- watchdogs --------------------------------------------------------------------
        c = self.clause(
            "command-watchdog",
            f"ACTIVE without commands for {COMMAND_TIMEOUT} s -> HOLD + COMMAND_WATCHDOG",
        )
        self.activate(None)
        m = p.mark()
        hit = p.wait(
            _is_status(
                lambda s: (
                    int(s["State"]) == ControllerState.HOLD
                    and bool(int(s["Faults"]) & Fault.COMMAND_WATCHDOG)
                )
            ),
            COMMAND_TIMEOUT + _SLACK,
            since=m,
        )
        self.ok(
            c,
            hit is not None,
            "tripped" if hit else "did not trip",
            [hit[1]] if hit else self.statuses(m)[-1:],
        )
        c = self.clause(
            "fault-reset", "FaultReset=1 with POSITION clears a watchdog HOLD -> ACTIVE"
        )
        self.activate(c)

        c = self.clause(
            "heartbeat-watchdog",
            f"ACTIVE without PC heartbeat for {HEARTBEAT_TIMEOUT} s -> HOLD + HEARTBEAT_WATCHDOG",
        )
        m = p.mark()
        p.hb_state = None
        deadline = time.monotonic() + HEARTBEAT_TIMEOUT + _SLACK
        hit = None
        while time.monotonic() < deadline and hit is None:
            p.command(held)  # same counter: feeds the command watchdog only
            hit = p.wait(
                _is_status(
                    lambda s: (
                        int(s["State"]) == ControllerState.HOLD
                        and bool(int(s["Faults"]) & Fault.HEARTBEAT_WATCHDOG)
                    )
                ),
                0.1,
                since=m,
            )
        p.hb_state = PcState.ACTIVE
        self.ok(
            c,
            hit is not None,
            "tripped" if hit else "did not trip",
            [hit[1]] if hit else self.statuses(m)[-1:],
        )
        self.activate(None)

        # --- stops ------------------------------------------------------------------------
        c = self.clause(
            "pc-stop", "EmergencyStop STOP Source=PC -> ESTOP, StopSource PC, EMERGENCY_STOP set"
        )
        m = p.mark()
        p.send(p.codec.emergency_stop(EStopAction.STOP, EStopSource.PC, EStopReason.USER, 0))
        hit = p.wait(
            _is_status(
                lambda s: (
                    int(s["State"]) == ControllerState.ESTOP
                    and int(s["StopSource"]) == EStopSource.PC
                    and bool(int(s["Faults"]) & Fault.EMERGENCY_STOP)
                )
            ),
            STATE_CHANGE_MAX,
            since=m,
        )
        self.ok(
            c,
            hit is not None,
            "ESTOP" if hit else "no ESTOP within 0.2 s",
            [hit[1]] if hit else self.statuses(m)[-1:],
        )
        p.hb_state = PcState.HOLD

        c = self.clause(
            "estop-ignores", "in ESTOP, POSITION+FaultReset and ResetRequest are ignored"
        )
        m = p.mark()
        p.next_counter()
        p.command(held, fault_reset=True)
        reset_counter = p.next_counter()
        p.send(p.codec.reset_request("rest", reset_counter))
        time.sleep(0.3)
        left = [
            r
            for r in self.statuses(m)
            if int(r.frame.signals["State"]) != ControllerState.ESTOP
            or int(r.frame.signals["CounterEcho"]) == reset_counter
        ]
        self.ok(
            c,
            not left,
            "stayed in ESTOP" if not left else "left ESTOP or ran the reset",
            left or self.statuses(m)[-1:],
        )

        c = self.clause(
            "pc-release", "EmergencyStop RESET Source=PC releases a PC stop -> READY, bit cleared"
        )
        self.release(c)

        c = self.clause("heartbeat-stop", "PcHeartbeat State=ESTOP latches ESTOP (Source PC)")
        m = p.mark()
        p.hb_state = PcState.ESTOP
        hit = p.wait(
            _is_status(
                lambda s: (
                    int(s["State"]) == ControllerState.ESTOP
                    and int(s["StopSource"]) == EStopSource.PC
                )
            ),
            HEARTBEAT_PERIOD + STATE_CHANGE_MAX + 0.05,
            since=m,
        )
        self.ok(
            c,
            hit is not None,
            "ESTOP" if hit else "no ESTOP",
            [hit[1]] if hit else self.statuses(m)[-1:],
        )
        p.hb_state = PcState.HOLD
        p.heartbeat(PcState.HOLD)
        self.release(None)

        c = self.clause(
            "operator-stop",
            "the button stops (Source OPERATOR); a PC RESET does not release it; "
            "the local reset does",
        )
        if self.operator is None:
            self.skip(c, "needs an operator at the gripper (--operator)")
        else:
            self.operator_stop(c)

        c = self.clause("malformed", "a frame of a wrong length or an unknown ID changes nothing")
        m = p.mark()
        before = p.last_status()
        p.send(
            can.Message(
                arbitration_id=int(FINGER_COMMAND_IDS[0]), data=bytes(2), is_extended_id=False
            )
        )
        p.send(can.Message(arbitration_id=0x555, data=bytes(8), is_extended_id=False))
        time.sleep(0.2)
        after = p.last_status()
        same = (
            before is not None
            and after is not None
            and int(after.signals["State"]) == int(before.signals["State"])
            and int(after.signals["CounterEcho"]) == int(before.signals["CounterEcho"])
        )
        self.ok(c, same, "unchanged" if same else "state or echo changed", self.statuses(m)[-1:])

        p.hb_state = PcState.STOPPING
        p.heartbeat(PcState.STOPPING)

    # --- steps --------------------------------------------------------------------------
    def wait_echo(self, counter: int, since: int, timeout: float) -> bool:
        p = self.p
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            hit = p.wait(_is_status(lambda s: int(s["CounterEcho"]) == counter), 0.05, since=since)
            if hit is not None:
                fingers = p.records(since, FINGER_FEEDBACK_IDS)
                echoed = {
                    r.frame.frame_id
                    for r in fingers
                    if int(r.frame.signals["CounterEcho"]) == counter
                }
                if len(echoed) == N_FINGERS:
                    return True
        return False

    def reset(self, posture: str) -> bool:
        p = self.p
        counter = p.next_counter()
        m = p.mark()
        p.send(p.codec.reset_request(posture, counter))
        hit = p.wait(
            _is_status(
                lambda s: (
                    int(s["CounterEcho"]) == counter and int(s["State"]) == ControllerState.READY
                )
            ),
            RESET_MAX,
            since=m,
        )
        return hit is not None and self.settle(posture)

    def settle(self, posture: str) -> bool:
        """Wait (up to RESET_MAX) until the fingers show ``posture`` within the tolerance."""
        p = self.p
        deadline = time.monotonic() + RESET_MAX
        while time.monotonic() < deadline:
            pos = p.positions_before(p.mark())
            if (
                pos is not None
                and np.nanmax(np.abs(pos - self.postures[posture])) <= RESET_TOLERANCE
            ):
                return True
            time.sleep(0.02)
        return False

    def activate(self, c: Clause | None) -> bool:
        p = self.p
        pos = p.positions_before(p.mark())
        target = self.postures["grasp"] if pos is None else np.where(np.isfinite(pos), pos, 0.0)
        counter = p.next_counter()
        m = p.mark()
        p.hb_state = PcState.ACTIVE
        p.command(target, fault_reset=True)
        ok = False
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline and not ok:
            ok = self.wait_echo(counter, m, 0.1) and (
                p.wait(_state(ControllerState.ACTIVE), 0.05, since=m) is not None
            )
        if c is not None:
            self.ok(
                c, ok, "ACTIVE, echoed" if ok else "not ACTIVE or not echoed", self.statuses(m)[:2]
            )
        return ok

    def release(self, c: Clause | None) -> bool:
        p = self.p
        m = p.mark()
        p.send(p.codec.emergency_stop(EStopAction.RESET, EStopSource.PC, EStopReason.NONE, 1))
        hit = p.wait(
            _is_status(
                lambda s: (
                    int(s["State"]) == ControllerState.READY
                    and not int(s["Faults"]) & Fault.EMERGENCY_STOP
                )
            ),
            STATE_CHANGE_MAX + _SLACK,
            since=m,
        )
        if c is not None:
            self.ok(
                c,
                hit is not None,
                "READY" if hit else "not released",
                [hit[1]] if hit else self.statuses(m)[-1:],
            )
        return hit is not None

    def operator_stop(self, c: Clause) -> None:
        p = self.p
        assert self.operator is not None
        m = p.mark()
        self.operator("press the emergency stop button at the gripper")
        hit = p.wait(
            _is_status(
                lambda s: (
                    int(s["State"]) == ControllerState.ESTOP
                    and int(s["StopSource"]) == EStopSource.OPERATOR
                )
            ),
            30.0,
            since=m,
        )
        frame = p.wait(
            lambda d: (
                d.frame_id == FrameId.EMERGENCY_STOP
                and int(d.signals["Source"]) == EStopSource.OPERATOR
            ),
            1.0,
            since=m,
        )
        if hit is None or frame is None:
            self.ok(
                c,
                False,
                "no ESTOP with StopSource OPERATOR and its EmergencyStop frame",
                self.statuses(m)[-1:],
            )
            return
        m2 = p.mark()
        p.send(p.codec.emergency_stop(EStopAction.RESET, EStopSource.PC, EStopReason.NONE, 2))
        time.sleep(0.3)
        released = [
            r for r in self.statuses(m2) if int(r.frame.signals["State"]) != ControllerState.ESTOP
        ]
        if released:
            self.ok(c, False, "a PC RESET released the operator's stop", released)
            return
        m3 = p.mark()
        self.operator("release the button and reset the stop locally at the controller")
        back = p.wait(_state(ControllerState.READY), 30.0, since=m3)
        self.ok(
            c,
            back is not None,
            "stopped by the button, kept through a PC RESET, released by the local reset"
            if back
            else "not READY after the local reset",
            [hit[1], frame[1], *([back[1]] if back else [])],
        )


def run_conformance(
    bus: can.BusABC,
    *,
    operator: Callable[[str], None] | None = None,
    control_period: float = 0.2,
) -> list[Clause]:
    """Run the scripted session on ``bus`` and return the verdict on every clause.

    ``operator`` is called with an instruction for a person at the gripper (press / reset the
    stop button); without it the operator clause is skipped. Takes about 10 s against a
    conforming controller (the command watchdog alone needs up to 5 s).
    """
    probe = _Probe(bus, Codec(), control_period)
    session = _Session(probe, operator)
    try:
        session.run()
    finally:
        probe.close()
    return session.clauses


def report(clauses: list[Clause]) -> str:
    """The verdicts as text: one line per clause, the frames that show a failure below it."""
    lines = []
    for c in clauses:
        lines.append(f"{c.verdict} {c.key}: {c.title} - {c.detail}")
        if c.passed is False:
            lines += [f"      {f}" for f in c.frames]
    n_fail = sum(c.passed is False for c in clauses)
    n_pass = sum(c.passed is True for c in clauses)
    n_skip = sum(c.passed is None for c in clauses)
    lines.append(f"{n_pass} passed, {n_fail} failed, {n_skip} skipped")
    return "\n".join(lines)


__all__ = ["Clause", "report", "run_conformance"]
