"""``CanBackend``: the gripper behind the CECX controller, over any python-can interface.

Lifecycle::

    configure   (constructor)  bus open, receive thread and PC heartbeat running, controller
                               heartbeat and protocol version checked, feedback readable,
                               no commands sent
    activate    activate()     first command = the currently measured positions (no jump)
    command / advance          targets clipped to the limits, then rate limited per cycle
    deactivate  deactivate()   Mode=IDLE: the controller holds the targets in force
    close       close()        deactivate, stop heartbeat thread, stop the Notifier, then
                               shut the bus down (only a bus this backend opened)

Timing model: ``advance()`` sends the command frames with a new rolling counter, then waits
until the controller reports (``ControllerStatus.CounterEcho`` = that counter and
``CommandAge`` >= ``control_period``) that the command has been in force for one control period
of *controller* time, and until the feedback frames of all 4 fingers of that burst echo the
counter. No wall-clock sleeping: against a lock-step simulated controller a cycle takes as long as
the physics; against the hardware it takes ``control_period``. Every wait has a wall-clock
timeout (see :class:`CanBackendConfig`) that ends in a :class:`HardwareError` saying what is
missing; on any such error the backend asks the controller to hold (Mode=HOLD) and refuses to
command until :meth:`activate` (or :meth:`reset`).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import can
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexgrip.backends.base import Backend, GripperState, HardwareError
from dexgrip.backends.can.imu import CanBusImu, ImuSample, ImuSource
from dexgrip.backends.can.protocol import (
    FINGER_FEEDBACK_IDS,
    POSITION_MAX,
    POSITION_MIN,
    PROTOCOL_VERSION,
    Codec,
    ControllerState,
    EStopAction,
    EStopReason,
    EStopSource,
    Fault,
    FrameId,
    MalformedFrame,
    Mode,
    PcState,
    ProtocolError,
    counter_next,
)
from dexgrip.constants import ACTORS_PER_FINGER, N_ACTORS, N_FINGERS

log = logging.getLogger(__name__)

#: Default actor limits, radians, per finger (actor 1 lateral +-14 deg, 2 swing +-16 deg,
#: 3 bend 0..56 deg): the actuator ranges of the shipped model (a test keeps them equal).
#: Configure the real gripper's own with ``actor_low=`` / ``actor_high=``.
DEFAULT_ACTOR_LOW = tuple(math.radians(d) for d in (-14.0, -16.0, 0.0)) * N_FINGERS
DEFAULT_ACTOR_HIGH = tuple(math.radians(d) for d in (14.0, 16.0, 56.0)) * N_FINGERS


@dataclass(frozen=True)
class CanBackendConfig:
    """Settings of :class:`CanBackend` (seconds are wall-clock unless noted)."""

    control_period: float = 0.2  # controller seconds one advance() lasts
    actor_low: tuple[float, ...] = DEFAULT_ACTOR_LOW  # rad, (12,), position limits
    actor_high: tuple[float, ...] = DEFAULT_ACTOR_HIGH  # rad, (12,)
    max_step: float = 0.5  # rad per actor per advance (rate limit); inf disables
    feedback_timeout: float = 0.5  # longest gap between ControllerStatus frames
    echo_timeout: float = 0.5  # longest wait for the counter echo of a command
    cycle_timeout: float | None = None  # longest advance(); None = max(5, 20 * control_period)
    connect_timeout: float = 2.0  # wait for the first controller heartbeat
    reset_timeout: float = 10.0  # wait for a posture reset to finish
    imu_timeout: float = 0.5  # oldest acceptable IMU sample at a reading
    require_imu: bool = True  # no (fresh) IMU sample is an error; else orientation is NaN
    heartbeat_period: float = 0.1  # PC heartbeat period
    retransmit: int = 3  # re-sends per cycle of a finger command frame the controller missed
    auto_activate: bool = True  # reset() activates the backend
    #: Posture name -> the 12 targets (rad) the controller holds after a reset to it, so that
    #: activation after reset() keeps them (else it holds the measured positions).
    postures: Mapping[str, tuple[float, ...]] | None = None

    def resolved_cycle_timeout(self) -> float:
        """``cycle_timeout`` with its default filled in, seconds."""
        if self.cycle_timeout is not None:
            return self.cycle_timeout
        return max(5.0, 20.0 * self.control_period)


class _Receiver(can.Listener):
    """Notifier listener: hands frames and receive errors to the backend, never raises."""

    def __init__(self, backend: CanBackend) -> None:
        self._backend = backend

    def on_message_received(self, msg: can.Message) -> None:
        try:
            self._backend._on_frame(msg)
        except Exception as exc:  # a bug here must not kill the receive thread
            log.exception("CAN receive handler failed")
            self._backend._on_rx_error(exc)

    def on_error(self, exc: Exception) -> None:
        self._backend._on_rx_error(exc)

    def stop(self) -> None:
        pass


class CanBackend(Backend):
    """The gripper over CAN, per the contract in ``gripper.dbc`` (see ``docs/can_protocol.md``).

    Configured like python-can: ``CanBackend(interface="socketcan", channel="can0",
    bitrate=500_000)``, or ``CanBackend(bus=existing_bus)`` (that bus is not shut down on close).
    Any :class:`CanBackendConfig` field may be given as a keyword (``control_period=0.2``).

    Args:
        imu: where the ball orientation comes from; default :class:`CanBusImu` (IMU frames on the
            bus, as the simulated controller sends them); a :class:`SerialImu` on hardware.
        record: path of a ``.blf`` / ``.asc`` log of every frame sent and received.
        dbc: another DBC file (must be protocol version 1.x).
        clock: monotonic clock used for staleness checks (injectable for tests).
    """

    def __init__(
        self,
        interface: str | None = None,
        channel: str | int | None = None,
        bitrate: int | None = 500_000,
        *,
        bus: can.BusABC | None = None,
        imu: ImuSource | None = None,
        config: CanBackendConfig | None = None,
        record: str | Path | None = None,
        dbc: str | Path | None = None,
        bus_kwargs: dict[str, Any] | None = None,
        clock: Callable[[], float] = time.monotonic,
        **overrides: Any,
    ) -> None:
        cfg = config or CanBackendConfig()
        if overrides:
            known = {f.name for f in fields(CanBackendConfig)}
            unknown = sorted(set(overrides) - known)
            if unknown:
                raise TypeError(f"unknown CanBackend settings {unknown}; known: {sorted(known)}")
            cfg = replace(cfg, **overrides)
        self.config = cfg
        self.control_period = float(cfg.control_period)
        if not self.control_period > 0:
            raise ValueError(f"control_period must be > 0 s, got {cfg.control_period}")
        self.actor_low = np.asarray(cfg.actor_low, dtype=np.float64)
        self.actor_high = np.asarray(cfg.actor_high, dtype=np.float64)
        if self.actor_low.shape != (N_ACTORS,) or self.actor_high.shape != (N_ACTORS,):
            raise ValueError(f"actor_low and actor_high need {N_ACTORS} values (ACTOR_NAMES order)")
        if np.any(self.actor_low >= self.actor_high):
            raise ValueError("actor_low must be below actor_high for every actor")
        if self.actor_low.min() < POSITION_MIN or self.actor_high.max() > POSITION_MAX:
            raise ValueError(
                f"actor limits must lie in the encodable range [{POSITION_MIN}, {POSITION_MAX}] rad"
            )
        if not cfg.max_step > 0:
            raise ValueError(f"max_step must be > 0 rad, got {cfg.max_step}")

        self.codec = Codec(dbc)
        self._clock = clock
        self._cond = threading.Condition()
        self._send_lock = threading.Lock()
        self.stats: Counter[str] = Counter()
        self._closed = False
        self._active = False
        self._fault: str | None = None
        self._estop: str | None = None
        self._rx_error: BaseException | None = None
        self._counter = 0
        self._step = 0
        self._targets = np.zeros(N_ACTORS)
        self._sent = False  # the current targets were sent with the current counter
        # feedback, written by the receive thread
        self._positions = np.full(N_ACTORS, np.nan)
        self._finger_echo = [-1] * N_FINGERS
        self._finger_burst = [-1] * N_FINGERS
        # CounterEcho of the last status frame before each finger's latest frame (reset checks)
        self._finger_after_echo: list[int | None] = [None] * N_FINGERS
        self._finger_status = [0] * N_FINGERS
        self._bursts = 0  # ControllerStatus frames received (duplicates not counted)
        self._fingers_since_status = 0
        self._status: dict[str, float] | None = None
        self._status_time = -math.inf
        self._reading_time = 0.0
        self._ctrl_heartbeat: dict[str, float] | None = None
        self._ctrl_heartbeat_time = -math.inf
        self._pc_hb_counter = 0
        self._estop_counter = 0
        self._pc_state = PcState.CONFIGURED

        self._own_imu = imu is None
        self.imu: ImuSource = CanBusImu() if imu is None else imu
        self._bus_imu = self.imu if isinstance(self.imu, CanBusImu) else None

        self._recorder: can.Listener | None = None
        self._notifier: can.Notifier | None = None
        self._hb_thread: threading.Thread | None = None
        self._hb_stop = threading.Event()
        self._own_bus = bus is None
        self.bus: can.BusABC | None = None
        try:
            if bus is None:
                bus = _open_bus(interface, channel, bitrate, bus_kwargs)
            self.bus = bus
            self.channel_info = str(getattr(self.bus, "channel_info", channel))
            if record is not None:
                from dexgrip.backends.can.recording import SessionRecorder

                self._recorder = SessionRecorder(record)
            self._notifier = can.Notifier(self.bus, [_Receiver(self)], timeout=0.05)
            self.imu.start()
            self._hb_thread = threading.Thread(
                target=self._heartbeat_loop, name="dexgrip-can-heartbeat", daemon=True
            )
            self._hb_thread.start()
            self._wait_for_controller()
        except BaseException:
            self.close()
            raise

    # --- lifecycle ------------------------------------------------------------------------
    @property
    def active(self) -> bool:
        """Whether commands are being sent (between activate and deactivate)."""
        return self._active

    def activate(self, targets: ArrayLike | None = None) -> GripperState:
        """Start commanding without a jump: the first command holds the gripper where it is.

        That is the measured positions, or ``targets`` (rad) when the caller knows what the
        controller already holds (after :meth:`reset`: the posture's targets, if configured in
        ``postures``). The first command re-uses the current counter, so a lock-step controller
        does not advance time; returns once all fingers echo it and the controller reports
        ACTIVE. Clears a PC-side fault and a controller watchdog hold (FaultReset); an emergency
        stop needs :meth:`reset_emergency_stop` first.
        """
        self._check_open()
        self._raise_if_estop()
        cfg = self.config
        with self._cond:
            ok = self._cond.wait_for(
                lambda: self._rx_error is not None or self._have_feedback(),
                timeout=cfg.feedback_timeout,
            )
            self._raise_if_rx_error()
            if not ok:
                raise HardwareError(
                    f"cannot activate: no feedback from the controller within "
                    f"{cfg.feedback_timeout} s (need all 4 FingerFeedback frames and "
                    "ControllerStatus)"
                )
            first = self._positions.copy() if targets is None else self.validate_targets(targets)
            bursts = self._bursts
        self._fault = None
        self._targets = np.clip(first, self.actor_low, self.actor_high)
        self._active = True
        self._pc_state = PcState.ACTIVE
        self._send_command(fault_reset=True)
        counter = self._counter
        timeout = cfg.feedback_timeout + cfg.echo_timeout
        try:
            with self._cond:
                ok = self._cond.wait_for(
                    lambda: (
                        self._rx_error is not None
                        or self._estop is not None
                        or (
                            self._bursts > bursts
                            and all(e == counter for e in self._finger_echo)
                            and all(b == self._bursts for b in self._finger_burst)
                            and self._status is not None
                            and int(self._status["State"]) == ControllerState.ACTIVE
                        )
                    ),
                    timeout=timeout,
                )
                self._raise_if_rx_error()
                self._raise_if_estop()
                if not ok:
                    raise HardwareError(
                        f"controller did not acknowledge activation (counter {counter}) within "
                        f"{timeout} s ({self._describe_status()})"
                    )
            self._sent = False
            return self.read()
        except HardwareError as exc:
            self._enter_fault(str(exc))
            raise

    def deactivate(self) -> None:
        """Stop commanding: Mode=IDLE, the controller holds the targets in force."""
        if self._active and not self._closed:
            self._active = False
            self._pc_state = PcState.CONFIGURED
            try:
                self._send_command(mode=Mode.IDLE)
            except HardwareError as exc:
                log.warning("deactivate could not reach the controller: %s", exc)
        self._active = False

    def close(self) -> None:
        """Deactivate, stop the heartbeat thread, the Notifier, then the bus. Idempotent."""
        if self._closed:
            return
        try:
            self.deactivate()
        finally:
            self._closed = True
            self._hb_stop.set()
            if self._hb_thread is not None:
                self._hb_thread.join(timeout=2.0)
                self._hb_thread = None
            if self._notifier is not None:
                self._notifier.stop(timeout=2.0)
                self._notifier = None
            if self._own_imu or self._bus_imu is not None:
                self.imu.close()
            if self._recorder is not None:
                self._recorder.stop()
                self._recorder = None
            if self._own_bus and self.bus is not None:
                self.bus.shutdown()
            self.bus = None

    # --- Backend interface ----------------------------------------------------------------
    def posture_targets(self, posture: str) -> NDArray[np.float64] | None:
        """The configured targets of ``posture`` (``CanBackendConfig.postures``), if any."""
        self.check_posture(posture)
        held = None if self.config.postures is None else self.config.postures.get(posture)
        return None if held is None else np.asarray(held, dtype=np.float64)

    def reset(
        self,
        posture: str = "rest",
        *,
        ball_quat: ArrayLike | None = None,
        seed: int | None = None,
    ) -> GripperState:
        """Ask the controller to move to ``posture`` and wait until it is done.

        ``ball_quat`` and ``seed`` go to the controller (a simulated one resets its ball and
        noise; the real PLC ignores them: the operator places the ball). Activates the backend
        when ``auto_activate`` (the default); clears a PC-side fault, not an emergency stop.
        """
        self.check_posture(posture)
        self._check_open()
        self._raise_if_estop()
        if self._active:
            self.deactivate()
        self._fault = None
        self._counter = counter_next(self._counter)
        counter = self._counter
        if ball_quat is not None:
            self._send(self.codec.reset_quat(ball_quat))
        self._send(
            self.codec.reset_request(posture, counter, seed=seed, has_quat=ball_quat is not None)
        )
        deadline = time.monotonic() + self.config.reset_timeout
        with self._cond:
            while True:
                self._raise_if_rx_error()
                self._raise_if_estop()
                st = self._status
                if st is not None and int(st["State"]) == ControllerState.ESTOP:
                    self._estop = self._estop or "emergency stop latched in the controller"
                    self._raise_if_estop()
                if (
                    st is not None
                    and int(st["CounterEcho"]) == counter
                    and int(st["State"]) == ControllerState.READY
                    and all(b == self._bursts for b in self._finger_burst)
                    # fingers sent after the reset: received after a status that echoed it (the
                    # burst before a reversed reset burst would otherwise pass as post-reset)
                    and all(e == counter for e in self._finger_after_echo)
                ):
                    break
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise HardwareError(
                        f"reset to {posture!r} not confirmed within {self.config.reset_timeout} s "
                        f"(controller status: {self._describe_status()})"
                    )
                self._cond.wait(timeout=min(remaining, 0.05))
        self._step = 0
        if self.config.auto_activate:
            held = None if self.config.postures is None else self.config.postures.get(posture)
            state = self.activate(held)
            self._step = 0
            return replace(state, step=0)
        return self.read()

    def command(self, targets: ArrayLike) -> NDArray[np.float64]:
        """Set the 12 targets (rad): clipped to the limits, then rate limited to ``max_step``
        per actor from the last command sent; sends them now and returns what was sent.

        Wrong shape / NaN / inf raise ``ValueError`` and change nothing.
        """
        clipped = self.validate_targets(targets)
        self._check_can_command()
        step = self.config.max_step
        limited = np.clip(clipped, self._targets - step, self._targets + step)
        if np.any(limited != clipped):
            self.stats["rate_limited_commands"] += 1
        self._targets = limited
        self._counter = counter_next(self._counter)
        self._send_command()
        return limited.copy()

    def advance(self) -> GripperState:
        """Wait until the current command has been in force for one control period.

        Re-sends the current targets with a new counter if :meth:`command` was not called since
        the last advance. Raises :class:`HardwareError` on stale feedback, a counter that is not
        echoed, a controller hold/fault/e-stop, a stale IMU or a bus error.
        """
        self._check_can_command()
        if not self._sent:
            self._counter = counter_next(self._counter)
            self._send_command()
        self._sent = False
        counter = self._counter
        cfg = self.config
        start = time.monotonic()
        deadline = start + cfg.resolved_cycle_timeout()
        retries = [0] * N_FINGERS
        retried_burst = -1
        try:
            with self._cond:
                while True:
                    self._raise_if_rx_error()
                    self._raise_if_estop()
                    now = time.monotonic()
                    st = self._status
                    echoed = st is not None and int(st["CounterEcho"]) == counter
                    if echoed:
                        self._raise_if_controller_holds(st)
                    if echoed and float(st["CommandAge"]) >= cfg.control_period - 5e-4:
                        burst = self._bursts
                        missing = [
                            f
                            for f in range(N_FINGERS)
                            if self._finger_echo[f] != counter or self._finger_burst[f] != burst
                        ]
                        if not missing:
                            break
                        lost = [f for f in missing if self._finger_echo[f] != counter]
                        if lost and burst != retried_burst:  # command frame lost: re-send
                            retried_burst = burst
                            for f in lost:
                                retries[f] += 1
                                if retries[f] > cfg.retransmit:
                                    raise HardwareError(
                                        f"finger {f + 1} does not echo command counter {counter} "
                                        f"after {cfg.retransmit} re-sends (echoes "
                                        f"{self._finger_echo[f]}): FingerCommand{f + 1} frames "
                                        "are lost"
                                    )
                                self.stats["retransmits"] += 1
                                self._send_finger(f, Mode.POSITION, False)
                    if self._clock() - self._status_time > cfg.feedback_timeout:
                        raise HardwareError(
                            f"feedback stale: no ControllerStatus frame for "
                            f"{self._clock() - self._status_time:.3f} s (limit "
                            f"{cfg.feedback_timeout} s); "
                            "is the controller running?"
                        )
                    if not echoed and now - start > cfg.echo_timeout:
                        echo = None if st is None else int(st["CounterEcho"])
                        raise HardwareError(
                            f"controller stopped echoing the command counter: sent {counter}, "
                            f"it echoes {echo} after {now - start:.3f} s "
                            f"(limit {cfg.echo_timeout} s)"
                        )
                    if now > deadline:
                        raise HardwareError(
                            f"cycle timeout: command {counter} not in force for "
                            f"{cfg.control_period} s of controller time within "
                            f"{cfg.resolved_cycle_timeout()} s ({self._describe_status()})"
                        )
                    self._cond.wait(timeout=min(0.05, max(1e-4, deadline - now)))
                self._reading_time = self._status_time
            self._step += 1
            state = self.read()
        except HardwareError as exc:
            self._enter_fault(str(exc))
            raise
        return state

    def read(self) -> GripperState:
        """The latest reading (no waiting). Raises HardwareError for a stale IMU."""
        self._check_open()
        sample = self._fresh_imu()
        with self._cond:
            st = self._status
            height = math.nan if st is None else float(st["IrHeight"])
            positions = self._positions.copy()
            t = self._reading_time
        if sample is None:
            quat = np.full(4, np.nan)
            euler = np.full(3, np.nan)
            gyro = accel = np.full(3, np.nan)
            imu_time = math.nan
        else:
            quat, euler, gyro, accel = sample.quat, sample.euler, sample.gyro, sample.accel
            imu_time = sample.time
        return GripperState(
            actor_positions=positions,
            actor_targets=self._targets.copy(),
            ball_height=height,
            ball_quat=np.array(quat, dtype=np.float64),
            ball_euler=np.array(euler, dtype=np.float64),
            gyro=np.array(gyro, dtype=np.float64),
            accel=np.array(accel, dtype=np.float64),
            time=float(t),
            imu_time=float(imu_time),
            step=self._step,
        )

    # --- emergency stop -------------------------------------------------------------------
    @property
    def emergency_stopped(self) -> str | None:
        """Why the emergency stop is latched, or None."""
        return self._estop

    def emergency_stop(self, reason: EStopReason = EStopReason.USER) -> None:
        """Send an emergency stop (highest-priority frame) and latch it here."""
        self._estop = self._estop or f"emergency stop by the PC ({reason.name})"
        self._active = False
        msg = self.codec.emergency_stop(
            EStopAction.STOP, EStopSource.PC, reason, self._estop_counter
        )
        self._estop_counter = counter_next(self._estop_counter)
        self._send(msg)

    def reset_emergency_stop(self, timeout: float = 2.0) -> None:
        """Release a latched emergency stop (explicitly) and wait for the controller to be READY.

        The backend is then configured but not active: call :meth:`reset` or :meth:`activate`.
        """
        self._check_open()
        self._send(
            self.codec.emergency_stop(
                EStopAction.RESET, EStopSource.PC, EStopReason.NONE, self._estop_counter
            )
        )
        self._estop_counter = counter_next(self._estop_counter)
        with self._cond:
            ok = self._cond.wait_for(
                lambda: (
                    self._status is not None
                    and int(self._status["State"]) != ControllerState.ESTOP
                    and self._status_time > self._estop_release_sent
                ),
                timeout=timeout,
            )
            if not ok:
                raise HardwareError(
                    f"emergency stop not released by the controller within {timeout} s "
                    f"({self._describe_status()})"
                )
            self._estop = None
        self._fault = None
        self._active = False

    _estop_release_sent = -math.inf

    # --- internals: sending ---------------------------------------------------------------
    def _send(self, msg: can.Message) -> None:
        if self.bus is None:
            raise HardwareError("the CAN backend is closed")
        if msg.arbitration_id == FrameId.EMERGENCY_STOP and msg.data[0] == EStopAction.RESET:
            self._estop_release_sent = self._clock()
        msg.timestamp = time.time()
        try:
            with self._send_lock:
                self.bus.send(msg, timeout=0.1)
        except can.CanError as exc:
            self.stats["tx_errors"] += 1
            raise HardwareError(
                f"bus error sending 0x{msg.arbitration_id:03X} on {self.channel_info}: {exc}"
            ) from exc
        self.stats["tx"] += 1
        if self._recorder is not None:
            self._recorder.record(msg, is_rx=False, channel=self.channel_info)

    def _send_finger(self, f: int, mode: Mode, fault_reset: bool) -> None:
        sl = slice(f * ACTORS_PER_FINGER, (f + 1) * ACTORS_PER_FINGER)
        targets = self._targets[sl]
        self._send(self.codec.finger_command(f + 1, targets, self._counter, mode, fault_reset))

    def _send_command(self, mode: Mode = Mode.POSITION, fault_reset: bool = False) -> None:
        for f in range(N_FINGERS):
            self._send_finger(f, mode, fault_reset)
        self._sent = mode == Mode.POSITION

    def _heartbeat_loop(self) -> None:
        period = self.config.heartbeat_period
        while True:
            try:
                hb = self.codec.pc_heartbeat(
                    self._pc_state, self._pc_hb_counter, self.control_period
                )
                self._send(hb)
            except HardwareError as exc:
                log.debug("PC heartbeat not sent: %s", exc)
            self._pc_hb_counter = counter_next(self._pc_hb_counter)
            if self._hb_stop.wait(period):
                return

    def _enter_fault(self, why: str) -> None:
        """Safe hold after an error: ask the controller to hold, refuse commands until activate."""
        self._fault = why
        was_active, self._active = self._active, False
        if was_active and self.bus is not None:
            try:
                self._send_command(mode=Mode.HOLD)
            except HardwareError:
                pass

    # --- internals: receiving (receive thread) --------------------------------------------
    def _on_frame(self, msg: can.Message) -> None:
        if self._recorder is not None:
            self._recorder.record(msg, is_rx=True, channel=self.channel_info)
        try:
            frame = self.codec.decode(msg)
        except MalformedFrame as exc:
            self.stats["malformed"] += 1
            log.debug("ignored: %s", exc)
            return
        except ProtocolError as exc:
            self.stats["unknown"] += 1
            log.debug("ignored: %s", exc)
            return
        now = self._clock()
        fid = frame.frame_id
        s = frame.signals
        with self._cond:
            self.stats["rx"] += 1
            if fid in FINGER_FEEDBACK_IDS:
                f = FINGER_FEEDBACK_IDS.index(fid)
                sl = slice(f * ACTORS_PER_FINGER, (f + 1) * ACTORS_PER_FINGER)
                self._positions[sl] = (s["Position1"], s["Position2"], s["Position3"])
                self._finger_echo[f] = int(s["CounterEcho"])
                self._finger_status[f] = int(s["Status"])
                self._finger_burst[f] = self._bursts + 1  # belongs to the next status frame
                self._finger_after_echo[f] = (
                    None if self._status is None else int(self._status["CounterEcho"])
                )
                self._fingers_since_status += 1
            elif fid == FrameId.CONTROLLER_STATUS:
                if s == self._status and self._fingers_since_status == 0:
                    self.stats["duplicate_status"] += 1  # same burst seen twice
                else:
                    self._bursts += 1
                self._fingers_since_status = 0
                self._status = s
                self._status_time = now
            elif fid == FrameId.CONTROLLER_HEARTBEAT:
                self._ctrl_heartbeat = s
                self._ctrl_heartbeat_time = now
            elif fid == FrameId.EMERGENCY_STOP:
                if int(s["Action"]) == EStopAction.STOP:
                    src = _name(EStopSource, s["Source"])
                    why = _name(EStopReason, s["Reason"])
                    self._estop = f"emergency stop from the {src} ({why})"
                    self._active = False
            elif self._bus_imu is not None and fid in _IMU_HANDLERS:
                _IMU_HANDLERS[fid](self._bus_imu, s, now)
            else:
                self.stats["ignored"] += 1
            self._cond.notify_all()

    def _on_rx_error(self, exc: BaseException) -> None:
        with self._cond:
            self.stats["rx_errors"] += 1
            if self._rx_error is None:
                self._rx_error = exc
            self._cond.notify_all()

    # --- internals: checks ----------------------------------------------------------------
    def _wait_for_controller(self) -> None:
        timeout = self.config.connect_timeout
        with self._cond:
            ok = self._cond.wait_for(
                lambda: self._ctrl_heartbeat is not None or self._rx_error is not None,
                timeout=timeout,
            )
            self._raise_if_rx_error()
            if not ok:
                raise HardwareError(
                    f"no ControllerHeartbeat on {self.channel_info} within {timeout} s: is the "
                    "controller powered, on this bus and at the same bitrate?"
                )
            hb = self._ctrl_heartbeat
        assert hb is not None
        version = (int(hb["VersionMajor"]), int(hb["VersionMinor"]))
        if version[0] != PROTOCOL_VERSION[0]:
            raise HardwareError(
                f"controller speaks CAN protocol {version[0]}.{version[1]}, dexgrip speaks "
                f"{PROTOCOL_VERSION[0]}.{PROTOCOL_VERSION[1]}: update the PLC program or dexgrip"
            )
        self.controller_version = version

    def _have_feedback(self) -> bool:
        return self._status is not None and all(e >= 0 for e in self._finger_echo)

    def _check_open(self) -> None:
        if self._closed or self.bus is None:
            raise HardwareError("the CAN backend is closed")

    def _check_can_command(self) -> None:
        self._check_open()
        self._raise_if_estop()
        with self._cond:
            self._raise_if_rx_error()
        if self._fault is not None:
            raise HardwareError(
                f"backend holds after an earlier error ({self._fault}); call activate() or reset()"
            )
        if not self._active:
            raise HardwareError("backend is not active; call reset() or activate() first")

    def _raise_if_estop(self) -> None:
        if self._estop is not None:
            self._active = False
            raise HardwareError(
                f"{self._estop} is latched; call reset_emergency_stop() explicitly, then reset()"
            )

    def _raise_if_rx_error(self) -> None:
        if self._rx_error is not None:
            raise HardwareError(f"bus error in the receive thread: {self._rx_error!r}")

    def _raise_if_controller_holds(self, st: dict[str, float]) -> None:
        state = int(st["State"])
        if state in (ControllerState.HOLD, ControllerState.FAULT, ControllerState.ESTOP):
            faults = Fault(int(st["Faults"]))
            raise HardwareError(
                f"controller is in {ControllerState(state).name} (faults: "
                f"{faults.name or int(faults)}); it holds the last targets"
            )

    def _fresh_imu(self) -> ImuSample | None:
        sample = self.imu.latest()
        now = self._clock()
        if sample is None or now - sample.time > self.config.imu_timeout:
            if self.config.require_imu:
                age = (
                    "no sample yet"
                    if sample is None
                    else f"last sample {now - sample.time:.3f} s old"
                )
                raise HardwareError(
                    f"IMU stale: {age} (limit {self.config.imu_timeout} s); check the ball's "
                    "battery and Bluetooth link"
                )
            return None
        return sample

    def _describe_status(self) -> str:
        st = self._status
        if st is None:
            return "no ControllerStatus received"
        state = int(st["State"])
        name = ControllerState(state).name if state in ControllerState._value2member_map_ else state
        return (
            f"state {name}, echo {int(st['CounterEcho'])}, age {float(st['CommandAge']):.3f} s, "
            f"faults {int(st['Faults'])}"
        )


def _imu_quat(imu: CanBusImu, s: dict[str, float], now: float) -> None:
    imu.on_quat(s)


def _imu_euler(imu: CanBusImu, s: dict[str, float], now: float) -> None:
    imu.on_euler(s, now)


def _imu_gyro(imu: CanBusImu, s: dict[str, float], now: float) -> None:
    imu.on_gyro(s)


def _imu_accel(imu: CanBusImu, s: dict[str, float], now: float) -> None:
    imu.on_accel(s)


_IMU_HANDLERS: dict[FrameId, Callable[[CanBusImu, dict[str, float], float], None]] = {
    FrameId.IMU_QUAT: _imu_quat,
    FrameId.IMU_EULER: _imu_euler,
    FrameId.IMU_GYRO: _imu_gyro,
    FrameId.IMU_ACCEL: _imu_accel,
}


def _name(kind: type[Any], value: float) -> str:
    try:
        return str(kind(int(value)).name.lower())
    except ValueError:
        return f"code {int(value)}"


def _open_bus(
    interface: str | None,
    channel: str | int | None,
    bitrate: int | None,
    bus_kwargs: dict[str, Any] | None,
) -> can.BusABC:
    """Open a python-can bus with clear errors for a missing / unknown / uninstalled interface."""
    if interface is None or channel is None:
        raise ValueError(
            "CanBackend needs interface= and channel= (e.g. interface='socketcan', "
            "channel='can0'; interface='virtual', channel='test') or bus=an open can.BusABC"
        )
    if interface not in can.VALID_INTERFACES:
        raise ValueError(
            f"unknown python-can interface {interface!r}; choose one of "
            f"{sorted(can.VALID_INTERFACES)}"
        )
    kwargs = dict(bus_kwargs or {})
    if bitrate is not None:
        if bitrate < 500_000:
            raise ValueError(f"the contract needs >= 500 kbit/s, got bitrate={bitrate}")
        if interface != "virtual":  # a virtual bus has no bit timing
            kwargs["bitrate"] = bitrate
    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except can.CanInterfaceNotImplementedError as exc:
        raise HardwareError(
            f"python-can interface {interface!r} is not usable here ({exc}); install its driver "
            "or the python package it needs (see the python-can docs for that interface)"
        ) from exc
    except (can.CanError, OSError) as exc:
        raise HardwareError(f"cannot open {interface} channel {channel!r}: {exc}") from exc


def sim_settings(backend: Backend) -> dict[str, Any]:
    """``actor_low`` / ``actor_high`` / ``postures`` keywords for a :class:`CanBackend` that talks
    to a simulated controller running ``backend`` (resets ``backend`` to read the postures;
    call it before starting the controller)."""
    postures = {}
    for name in backend.postures:
        postures[name] = tuple(float(v) for v in backend.reset(name).actor_targets)
    return {
        "actor_low": tuple(float(v) for v in backend.actor_low),
        "actor_high": tuple(float(v) for v in backend.actor_high),
        "postures": postures,
    }


__all__ = ["CanBackend", "CanBackendConfig", "HardwareError", "sim_settings"]
