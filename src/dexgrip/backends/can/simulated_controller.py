"""A stand-in for the CECX controller: the CAN contract in Python on top of any :class:`Backend`.

The controller owns a bus and one thread. It receives command, reset, heartbeat and
emergency-stop frames, runs the physics of the wrapped backend (``backend.command`` /
``advance`` / ``read``; a :class:`~dexgrip.backends.mujoco_backend.MujocoBackend` in practice) and
answers with feedback bursts: 4 ``FingerFeedback`` frames, the 4 IMU frames of the simulated
ball (``ImuQuat/Euler/Gyro/Accel``: in simulation the IMU travels on the same bus) and the
``ControllerStatus`` frame, last.

Clock modes:

* **lock-step** (``time_scale=None``, the default; for tests and fast training): physics only
  advances when a new command counter arrives; the controller then runs ticks (one tick = one
  ``backend.advance()`` = ``backend.control_period`` of controller time) until the command's age
  reaches the PC's control period (announced in its heartbeat), sending a burst after each tick.
* **real time / scaled** (``time_scale=s``): one tick every ``backend.control_period * s`` wall
  seconds, whatever the PC does; ``s=1`` is real time, ``s=20`` is 20x slower than real time
  (the paper: the real gripper is ~20x slower than its simulation), ``s=0.05`` 20x faster.

In both modes the latest burst is re-sent every ``refresh_period`` wall seconds when no tick
happened, so feedback stays readable (and lost frames are replaced) while the PC computes;
not while a lock-step command set is being assembled (at most ``assembly_timeout``), whose
fingers already echo the new counter before its tick has moved them.

It follows the state table of ``docs/can_protocol.md``: BOOT (``boot_time`` wall seconds,
frames ignored, heartbeats only, a new ``BootId`` in the first frame sent) -> READY; READY ->
ACTIVE only on a POSITION command with ``FaultReset=1`` (the PC's activation); Mode IDLE/HOLD
-> READY with the targets in force frozen. Controller-side watchdog: in ``ACTIVE``, no command
frame for ``command_timeout`` wall seconds, or (once one was seen) no PC heartbeat for
``heartbeat_timeout``, trips it: state ``HOLD`` (the targets in force are frozen, so a grasped
ball stays grasped) and a fault bit.
Hardware faults (:meth:`SimulatedController.inject_fault`, :meth:`set_encoder_fault`) enter
``FAULT``, holding. ``FaultReset=1`` with ``Mode=POSITION`` clears latched faults whose cause is
gone and enters ACTIVE when none is left. An emergency stop (from the PC, a PcHeartbeat with
State=ESTOP, or :meth:`SimulatedController.trigger_emergency_stop` = the operator's button)
latches ``ESTOP`` with the same frozen targets; an ``EmergencyStop`` RESET from the PC releases
only a PC stop, :meth:`SimulatedController.reset_local_stop` (the local reset at the gripper)
releases any stop the PC's heartbeat does not hold.

Command line::

    dexgrip hw sim-controller --interface virtual --channel NAME

(a ``virtual`` channel only reaches buses in the same process; to serve another process use
``--interface socketcan --channel vcan0`` or ``--interface udp_multicast``).
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import can
import numpy as np
from numpy.typing import NDArray

from dexgrip.backends.base import Backend, GripperState
from dexgrip.backends.can.protocol import (
    COUNTER_NONE,
    FINGER_COMMAND_IDS,
    POSTURE_CODES,
    Codec,
    ControllerState,
    Decoded,
    EStopAction,
    EStopReason,
    EStopSource,
    Fault,
    FingerStatus,
    FrameId,
    Mode,
    PcState,
    ProtocolError,
    ResetFlag,
    enum_member,
    rolling_next,
)
from dexgrip.constants import ACTORS_PER_FINGER, N_ACTORS, N_FINGERS, POSTURES

log = logging.getLogger(__name__)

#: A hook applied to every frame the controller sends (tx) or receives (rx): return the frames
#: to pass on (none = drop, two = duplicate, held ones later = delay / reorder, edited = corrupt).
FrameFilter = Callable[[can.Message], Iterable[can.Message]]

_HOLD_STATES = (
    ControllerState.BOOT,
    ControllerState.READY,
    ControllerState.HOLD,
    ControllerState.FAULT,
    ControllerState.ESTOP,
)
#: Faults a FaultReset clears at once (their cause is the PC's silence, now over).
_WATCHDOGS = Fault.COMMAND_WATCHDOG | Fault.HEARTBEAT_WATCHDOG


@dataclass(frozen=True)
class ControllerConfig:
    """Timing and safety settings of the simulated controller (wall seconds unless noted)."""

    time_scale: float | None = None  # None = lock-step; else wall s per controller s
    refresh_period: float = 0.02  # re-send the latest burst when no tick happened for this long
    heartbeat_period: float = 0.1  # controller heartbeat period
    command_timeout: float = 5.0  # ACTIVE with no command frame for this long -> HOLD
    heartbeat_timeout: float = 1.0  # ACTIVE with no PC heartbeat for this long -> HOLD
    assembly_timeout: float = 0.1  # lock-step: longest wait for all 4 frames of a command set
    position_tolerance: float = 0.02  # rad, FingerStatus.IN_POSITION
    poll: float = 0.01  # longest recv() wait, bounds the reaction time of the loop
    version: tuple[int, int] | None = None  # protocol version to announce (None = the DBC's)
    boot_time: float = 0.0  # wall s in BOOT at start (frames ignored, heartbeats only)
    boot_id: int | None = None  # 1..65535 announced after boot; None = a new random one


class SimulatedController:
    """CECX stand-in on a CAN bus, running ``backend``'s physics. Use as a context manager.

    Args:
        backend: any :class:`Backend`; only this controller's thread touches it once started.
        bus: an open python-can bus; or give ``interface``/``channel`` (+ ``bus_kwargs``) and the
            controller opens (and later shuts down) its own.
        config: :class:`ControllerConfig`; keyword ``overrides`` replace single fields.
        tx_filter / rx_filter: :data:`FrameFilter` hooks for fault injection.
        reset_posture: posture to reset the backend to at start.
        own_backend: close ``backend`` when the controller closes.
    """

    def __init__(
        self,
        backend: Backend,
        bus: can.BusABC | None = None,
        *,
        interface: str | None = None,
        channel: str | None = None,
        bitrate: int | None = None,
        bus_kwargs: dict[str, Any] | None = None,
        config: ControllerConfig | None = None,
        tx_filter: FrameFilter | None = None,
        rx_filter: FrameFilter | None = None,
        reset_posture: str = "rest",
        own_backend: bool = False,
        codec: Codec | None = None,
        **overrides: Any,
    ) -> None:
        cfg = config or ControllerConfig()
        if overrides:
            try:
                cfg = ControllerConfig(**{**cfg.__dict__, **overrides})
            except TypeError as exc:
                raise TypeError(f"unknown controller setting: {exc}") from None
        if cfg.time_scale is not None and not cfg.time_scale > 0:
            raise ValueError(f"time_scale must be > 0 or None (lock-step), got {cfg.time_scale}")
        self.config = cfg
        self.backend = backend
        self.codec = codec or Codec()
        self.tx_filter = tx_filter
        self.rx_filter = rx_filter
        self._reset_posture = reset_posture
        self._own_backend = own_backend
        if bus is None:
            if interface is None or channel is None:
                raise ValueError("give an open bus, or both interface= and channel=")
            kwargs = dict(bus_kwargs or {})
            if bitrate is not None:
                kwargs["bitrate"] = bitrate
            bus = can.Bus(interface=interface, channel=channel, **kwargs)
            self._own_bus = True
        else:
            self._own_bus = False
        self.bus = bus
        self.dt = float(backend.control_period)

        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._cond = threading.Condition()
        self._estop_request: EStopReason | None = None
        self.error: BaseException | None = None
        self.stats: Counter[str] = Counter()

        # controller state (touched by the controller thread only, read under _cond)
        self.state = ControllerState.BOOT
        self.faults = Fault(0)
        self.time = 0.0  # controller time, s (discrete: ticks * dt)
        self.ticks = 0
        self._targets = np.zeros(N_ACTORS)
        self._clipped = np.zeros(N_FINGERS, dtype=bool)
        self._reading: GripperState | None = None
        self._finger_echo = [COUNTER_NONE] * N_FINGERS
        self._echo = COUNTER_NONE
        self._echo_time = 0.0
        self._pending: int | None = None  # lock-step: new counter waiting for its frames
        self._pending_since = 0.0
        self._pending_fingers: set[int] = set()
        self._pc_period: float | None = None
        self._last_command_wall: float | None = None
        self._last_pc_heartbeat_wall: float | None = None
        self._reset_quat: NDArray[np.float64] | None = None
        self._hb_counter = 0
        self._estop_counter = 0
        self._imu_seq = 0
        self.estop_source: EStopSource | None = None
        self.estop_reason: EStopReason | None = None
        self.boot_id = cfg.boot_id or _new_boot_id()
        self.version = cfg.version
        self._boot_until = 0.0
        self._conditions = Fault(0)  # hardware faults whose cause is present now
        self._encoder_faults: set[int] = set()  # fingers 0..3 with an encoder fault
        self._pc_heartbeat_state: int | None = None
        self._local_reset = False
        self._reboot_request: tuple[int, int] | bool | None = False

    # --- lifecycle ------------------------------------------------------------------------
    def start(self) -> SimulatedController:
        """Reset the backend, start the controller thread; returns self. Idempotent."""
        if self._thread is not None:
            return self
        reading = self.backend.reset(self._reset_posture)
        self._reading = reading
        self._targets = np.array(reading.actor_targets, dtype=np.float64)
        self._stop.clear()
        self._thread = threading.Thread(
            target=self._run, name="dexgrip-sim-controller", daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop and join the controller thread (the bus stays open)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            if self._thread.is_alive():  # pragma: no cover - would be a bug
                raise RuntimeError("simulated controller thread did not stop")
            self._thread = None

    def close(self) -> None:
        """Stop the thread, then shut down the bus (if owned) and the backend (if owned)."""
        self.stop()
        if self._own_bus:
            self.bus.shutdown()
            self._own_bus = False
        if self._own_backend:
            self.backend.close()
            self._own_backend = False

    def __enter__(self) -> SimulatedController:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def running(self) -> bool:
        """Whether the controller thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def trigger_emergency_stop(self, reason: EStopReason = EStopReason.BUTTON) -> None:
        """The operator presses the stop button: latch ESTOP and send an EmergencyStop frame."""
        with self._cond:
            self._estop_request = reason
            self._cond.notify_all()

    def reset_local_stop(self) -> None:
        """The operator's local reset at the gripper: releases a latched stop of any source,
        unless the PC's heartbeat holds its own (State=ESTOP)."""
        with self._cond:
            self._local_reset = True
            self._cond.notify_all()

    def inject_fault(self, fault: Fault, present: bool = True) -> None:
        """A hardware fault's cause appears (``present``) or goes away: PRESSURE_LOW,
        IR_SENSOR or INTERNAL. The latched bit stays until a FaultReset (INTERNAL: until a
        reboot)."""
        if fault & ~(Fault.PRESSURE_LOW | Fault.IR_SENSOR | Fault.INTERNAL):
            raise ValueError(
                f"inject_fault takes PRESSURE_LOW, IR_SENSOR or INTERNAL, got {fault!r}"
            )
        with self._cond:
            if present:
                self._conditions |= fault
            elif fault != Fault.INTERNAL:
                self._conditions &= ~fault
            self._cond.notify_all()

    def set_encoder_fault(self, finger: int, present: bool = True) -> None:
        """Finger 1..4 reports ENCODER_FAULT (``present``) or a plausible reading again."""
        if finger not in range(1, N_FINGERS + 1):
            raise ValueError(f"finger must be 1..{N_FINGERS}, got {finger!r}")
        with self._cond:
            if present:
                self._encoder_faults.add(finger - 1)
            else:
                self._encoder_faults.discard(finger - 1)
            self._cond.notify_all()

    def reboot(self, version: tuple[int, int] | None = None) -> None:
        """Restart the controller program: BOOT for ``boot_time``, a new boot id, echoes 0,
        faults and stops cleared (INTERNAL too); announce ``version`` afterwards if given."""
        with self._cond:
            self._reboot_request = version
            self._conditions &= ~Fault.INTERNAL
            self._cond.notify_all()

    def wait_until(
        self, predicate: Callable[[SimulatedController], bool], timeout: float = 2.0
    ) -> bool:
        """Block until ``predicate(self)`` holds (checked after every loop pass) or timeout."""
        with self._cond:
            return self._cond.wait_for(lambda: predicate(self), timeout=timeout)

    def reading(self) -> GripperState | None:
        """The latest physics reading (for tests)."""
        with self._cond:
            return self._reading

    # --- the loop -------------------------------------------------------------------------
    def _run(self) -> None:
        cfg = self.config
        try:
            now = time.monotonic()
            self._boot(now)  # sends the first heartbeat
            self._next_tick = now + self._tick_wall()
            self._send_burst()
            while not self._stop.is_set():
                now = time.monotonic()
                wait = min(cfg.poll, max(0.0, self._next_due(now) - now))
                msg = self.bus.recv(timeout=wait)
                if msg is not None:
                    frames = self.rx_filter(msg) if self.rx_filter is not None else (msg,)
                    for frame in frames:
                        if self.state == ControllerState.BOOT:
                            self.stats["ignored_in_boot"] += 1
                        else:
                            self._handle(frame)
                self._service(time.monotonic())
                with self._cond:
                    self._cond.notify_all()
        except Exception as exc:  # keep the error for the owner; never kill the process
            log.exception("simulated controller stopped on an error")
            self.error = exc
            with self._cond:
                self._cond.notify_all()

    def _tick_wall(self) -> float:
        scale = self.config.time_scale
        return math.inf if scale is None else self.dt * scale

    def _next_due(self, now: float) -> float:
        due = self._next_heartbeat
        if self.config.time_scale is not None:
            due = min(due, self._next_tick)
        if self._pending is not None:
            due = min(due, self._pending_since + self.config.assembly_timeout)
        else:  # no refresh while a lock-step command set is assembled (see _service)
            due = min(due, self._last_burst_wall + self.config.refresh_period)
        return due

    def _boot(self, now: float) -> None:
        """Enter BOOT (echoes 0, targets = the measured positions); READY after boot_time."""
        self._finger_echo = [COUNTER_NONE] * N_FINGERS
        self._echo = COUNTER_NONE
        self._echo_time = self.time
        self._pending = None
        self.faults = Fault(0)
        self.estop_source = self.estop_reason = None
        self._last_command_wall = self._last_pc_heartbeat_wall = None
        if self._reading is not None:
            self._targets = np.array(self._reading.actor_positions, dtype=np.float64)
        self._clipped[:] = False
        self._set_state(ControllerState.BOOT)
        self._boot_until = now + self.config.boot_time
        if self.config.boot_time <= 0:
            self._set_state(ControllerState.READY)
        # The first frame after a start is a heartbeat with the new BootId: frames of one node
        # arrive in order, so the PC knows of the reboot before any feedback from after it.
        self._send_heartbeat()
        self._next_heartbeat = now + self.config.heartbeat_period

    def _service(self, now: float) -> None:
        cfg = self.config
        with self._cond:
            request, self._estop_request = self._estop_request, None
            local_reset, self._local_reset = self._local_reset, False
            reboot, self._reboot_request = self._reboot_request, False
        if reboot is not False:
            self.boot_id = self.boot_id % 65535 + 1
            if reboot is not None:
                self.version = reboot  # type: ignore[assignment]
            self.stats["reboots"] += 1
            self._boot(now)
        if self.state == ControllerState.BOOT:
            if now >= self._boot_until:
                self._set_state(ControllerState.READY)
            else:
                if now >= self._next_heartbeat:
                    self._send_heartbeat()
                    self._next_heartbeat = now + cfg.heartbeat_period
                return
        if local_reset and self.state == ControllerState.ESTOP:
            if self._pc_heartbeat_state == PcState.ESTOP:
                self.stats["local_reset_refused"] += 1  # the PC holds its own stop
            else:
                self._release_estop()
        self._update_faults()
        if request is not None:
            self._latch_estop(EStopSource.OPERATOR, request)
            self._send(
                self.codec.emergency_stop(
                    EStopAction.STOP, EStopSource.OPERATOR, request, self._estop_counter
                )
            )
            self._estop_counter = rolling_next(self._estop_counter)
        if self.state == ControllerState.ACTIVE:
            if (
                self._last_command_wall is not None
                and now - self._last_command_wall > cfg.command_timeout
            ):
                self._trip(Fault.COMMAND_WATCHDOG)
            elif (
                self._last_pc_heartbeat_wall is not None
                and now - self._last_pc_heartbeat_wall > cfg.heartbeat_timeout
            ):
                self._trip(Fault.HEARTBEAT_WATCHDOG)
        if cfg.time_scale is None:
            if self._pending is not None and (
                len(self._pending_fingers) == N_FINGERS
                or now - self._pending_since >= cfg.assembly_timeout
            ):
                self._pending = None
                period = self._pc_period or self.dt
                while True:  # at least one tick, until the command is a period old
                    self._tick()
                    if self.time - self._echo_time >= period - 1e-9:
                        break
        elif now >= self._next_tick:
            self._tick()
            self._next_tick += self._tick_wall()
            if self._next_tick < now:  # fell behind (slow physics): do not try to catch up
                self.stats["late_ticks"] += 1
                self._next_tick = now + self._tick_wall()
        # A refresh while a lock-step set is assembled would pair fingers that already echo the
        # new counter with positions from before its tick: a PC that sees the burst reordered
        # (status first) could take those positions as the new command's result.
        if self._pending is None and now - self._last_burst_wall >= cfg.refresh_period:
            self._send_burst()
            self.stats["refresh_bursts"] += 1
        if now >= self._next_heartbeat:
            self._send_heartbeat()
            self._next_heartbeat = now + cfg.heartbeat_period

    def _tick(self) -> None:
        self.backend.command(self._targets)
        reading = self.backend.advance()
        with self._cond:
            self._reading = reading
            self.time += self.dt
            self.ticks += 1
        self._imu_seq += 1
        self._send_burst()

    def _trip(self, fault: Fault) -> None:
        self.faults |= fault
        self._set_state(ControllerState.HOLD)
        self.stats["watchdog_trips"] += 1
        log.warning("controller watchdog: %s, holding", fault.name)

    def _latch_estop(self, source: EStopSource, reason: EStopReason) -> None:
        if self.state == ControllerState.ESTOP:
            return  # the first stop's source stays
        self.faults |= Fault.EMERGENCY_STOP
        self.estop_source, self.estop_reason = source, reason
        self._set_state(ControllerState.ESTOP)
        self._pending = None
        self.stats["estops"] += 1

    def _release_estop(self) -> None:
        self.faults &= ~(Fault.EMERGENCY_STOP | _WATCHDOGS)
        self.estop_source = self.estop_reason = None
        self._set_state(ControllerState.FAULT if self.faults else ControllerState.READY)
        self.stats["estop_releases"] += 1
        self._send_burst()

    def _update_faults(self) -> None:
        """Latch hardware faults whose cause is present; enter FAULT from any moving state."""
        present = self._conditions | (Fault.ENCODER if self._encoder_faults else Fault(0))
        if present & ~self.faults:
            self.faults |= present
            if self.state in (
                ControllerState.READY,
                ControllerState.ACTIVE,
                ControllerState.HOLD,
                ControllerState.RESETTING,
            ):
                self._set_state(ControllerState.FAULT)
                self._pending = None
                self.stats["faults"] += 1

    def _set_state(self, state: ControllerState) -> None:
        with self._cond:
            self.state = state

    # --- receive --------------------------------------------------------------------------
    def _handle(self, msg: can.Message) -> None:
        try:
            frame = self.codec.decode(msg)
        except ProtocolError as exc:
            self.stats["malformed" if "bytes" in str(exc) else "unknown"] += 1
            log.debug("controller ignored a frame: %s", exc)
            return
        self.stats["rx"] += 1
        fid = frame.frame_id
        if fid in FINGER_COMMAND_IDS:
            self._on_command(FINGER_COMMAND_IDS.index(fid), frame)
        elif fid == FrameId.PC_HEARTBEAT:
            self._last_pc_heartbeat_wall = time.monotonic()
            period = float(frame.signals["ControlPeriod"])
            self._pc_period = period if period > 0 else None
            self._pc_heartbeat_state = int(frame.signals["State"])
            if self._pc_heartbeat_state == PcState.ESTOP and self.state != ControllerState.ESTOP:
                self._latch_estop(EStopSource.PC, EStopReason.USER)
                self.stats["estop_by_heartbeat"] += 1
                self._send_burst()
        elif fid == FrameId.EMERGENCY_STOP:
            self._on_estop(frame)
        elif fid == FrameId.RESET_QUAT:
            s = frame.signals
            self._reset_quat = np.array([s["QuatW"], s["QuatX"], s["QuatY"], s["QuatZ"]])
        elif fid == FrameId.RESET_REQUEST:
            self._on_reset(frame)
        else:
            self.stats["not_for_controller"] += 1

    def _on_command(self, finger: int, frame: Decoded) -> None:
        s = frame.signals
        counter = int(s["Counter"])
        mode = int(s["Mode"])
        self._last_command_wall = time.monotonic()
        self._finger_echo[finger] = counter
        if counter != self._echo:
            self._echo = counter
            self._echo_time = self.time
            # lock-step: a new counter runs the physics, except the activation (FaultReset=1):
            # it holds where the gripper is, so no controller time needs to pass for it
            if self.config.time_scale is None and not s["FaultReset"]:
                self._pending = counter
                self._pending_since = time.monotonic()
                self._pending_fingers = set()
        if self._pending == counter:
            self._pending_fingers.add(finger)
        state = self.state
        if state == ControllerState.ESTOP:
            return
        if state in (ControllerState.READY, ControllerState.HOLD, ControllerState.FAULT):
            if not (s["FaultReset"] and mode == Mode.POSITION):
                if mode == Mode.POSITION:
                    self.stats["position_ignored_not_active"] += 1
                return
            present = self._conditions | (Fault.ENCODER if self._encoder_faults else Fault(0))
            self.faults = present  # watchdogs and faults whose cause is gone are cleared
            if self.faults:
                self._set_state(ControllerState.FAULT)
                return
            self._set_state(ControllerState.ACTIVE)
            # both watchdogs start on entering ACTIVE
            self._last_command_wall = time.monotonic()
            if self._last_pc_heartbeat_wall is not None:
                self._last_pc_heartbeat_wall = self._last_command_wall
        if mode == Mode.POSITION:
            lo = self.backend.actor_low[finger * 3 : finger * 3 + 3]
            hi = self.backend.actor_high[finger * 3 : finger * 3 + 3]
            wanted = np.array([s["Target1"], s["Target2"], s["Target3"]])
            clipped = np.clip(wanted, lo, hi)
            self._clipped[finger] = bool(np.any(clipped != wanted))
            self._targets[finger * 3 : finger * 3 + 3] = clipped
        elif mode in (Mode.IDLE, Mode.HOLD):
            if self.state == ControllerState.ACTIVE:
                self._set_state(ControllerState.READY)  # hold: targets in force stay frozen
        else:
            self.stats["bad_mode"] += 1
        if s["FaultReset"] and finger == N_FINGERS - 1 and self._pending is None:
            self._send_burst()  # acknowledge the activation without waiting for a refresh

    def _on_estop(self, frame: Decoded) -> None:
        s = frame.signals
        action = int(s["Action"])
        if action == EStopAction.STOP:
            self._latch_estop(
                enum_member(EStopSource, s["Source"]), enum_member(EStopReason, s["Reason"])
            )
        elif action == EStopAction.RESET and self.state == ControllerState.ESTOP:
            if int(s["Source"]) == EStopSource.PC and self.estop_source == EStopSource.PC:
                self._release_estop()
            else:  # an operator's or the controller's stop needs the local reset
                self.stats["release_refused"] += 1
        self._send_burst()

    def _on_reset(self, frame: Decoded) -> None:
        s = frame.signals
        present = self._conditions | (Fault.ENCODER if self._encoder_faults else Fault(0))
        if self.state == ControllerState.ESTOP or (self.state == ControllerState.FAULT and present):
            self.stats["reset_refused"] += 1
            self._send_burst()
            return
        counter = int(s["Counter"])
        if counter == self._echo and self.state == ControllerState.READY:
            self.stats["reset_repeated"] += 1  # a re-sent request already done
            self._send_burst()
            return
        code = int(s["Posture"])
        if code not in POSTURE_CODES.values():
            self.stats["bad_posture"] += 1
            return
        flags = ResetFlag(int(s["Flags"]) & 0x3)
        quat = self._reset_quat if ResetFlag.HAS_QUAT in flags else None
        seed = int(s["Seed"]) if ResetFlag.HAS_SEED in flags else None
        reading = self.backend.reset(POSTURES[code], ball_quat=quat, seed=seed)
        self._reset_quat = None
        with self._cond:
            self._reading = reading
        self._targets = np.array(reading.actor_targets, dtype=np.float64)
        self._pending = None
        self.faults = Fault(0)  # watchdogs and faults whose cause is gone
        self._clipped[:] = False
        self._set_state(ControllerState.READY)
        self._echo = counter
        self._echo_time = self.time
        self._imu_seq += 1
        self.stats["resets"] += 1
        self._send_burst()

    # --- transmit -------------------------------------------------------------------------
    def _send(self, msg: can.Message) -> None:
        frames = self.tx_filter(msg) if self.tx_filter is not None else (msg,)
        for frame in frames:
            try:
                self.bus.send(frame, timeout=0.1)
            except can.CanError as exc:
                self.stats["tx_errors"] += 1
                log.debug("controller send failed: %s", exc)
            else:
                self.stats["tx"] += 1

    _last_burst_wall = -math.inf
    _next_heartbeat = 0.0
    _next_tick = math.inf

    def _send_burst(self) -> None:
        reading = self._reading
        if reading is None:
            return
        pos = np.asarray(reading.actor_positions, dtype=np.float64)
        holding = self.state in _HOLD_STATES
        tol = self.config.position_tolerance
        for f in range(N_FINGERS):
            sl = slice(f * ACTORS_PER_FINGER, (f + 1) * ACTORS_PER_FINGER)
            status = FingerStatus(0)
            if np.all(np.abs(pos[sl] - self._targets[sl]) <= tol):
                status |= FingerStatus.IN_POSITION
            lo, hi = self.backend.actor_low[sl], self.backend.actor_high[sl]
            if np.any(pos[sl] <= lo + 1e-3) or np.any(pos[sl] >= hi - 1e-3):
                status |= FingerStatus.AT_LIMIT
            if self._clipped[f]:
                status |= FingerStatus.TARGET_CLIPPED
            if holding:
                status |= FingerStatus.HOLDING
            if f in self._encoder_faults:
                status |= FingerStatus.ENCODER_FAULT
            self._send(self.codec.finger_feedback(f + 1, pos[sl], self._finger_echo[f], status))
        for msg in self.codec.imu_frames(
            reading.ball_quat, reading.ball_euler, reading.gyro, reading.accel, self._imu_seq
        ):
            self._send(msg)
        ir_ok = not (self._conditions & Fault.IR_SENSOR)
        self._send(
            self.codec.controller_status(
                reading.ball_height if ir_ok else 0.0,
                int(self.faults),
                self.state,
                self._echo,
                self.time - self._echo_time,
                self.ticks,
                stop_source=int(self.estop_source or EStopSource.NONE),
            )
        )
        self._last_burst_wall = time.monotonic()

    def _send_heartbeat(self) -> None:
        self._send(
            self.codec.controller_heartbeat(
                self.state, self._hb_counter, self.version, boot_id=self.boot_id
            )
        )
        self._hb_counter = rolling_next(self._hb_counter)


def _new_boot_id() -> int:
    """A boot id 1..65535 (from the OS's entropy: a controller has no seed to inject)."""
    return int.from_bytes(os.urandom(2), "little") % 65535 + 1
