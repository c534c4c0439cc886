"""``CanBackend``: the gripper behind the CECX controller, over any python-can interface.

Lifecycle (the safety states of :class:`~dexgrip.backends.can.safety.SafetyMachine`)::

    CONFIGURED  (constructor)  bus open, receive thread and PC heartbeat running, controller
                               heartbeat, protocol version and boot id read, feedback readable,
                               no commands sent
    ACTIVE      activate()     first command = the measured positions (or the posture's
                               targets, rate limited from the measured positions): no jump
                command / advance   targets clipped to the limits, rate limited per cycle
    CONFIGURED  deactivate()   Mode=IDLE: the controller holds the targets in force
    HOLD        any error      Mode=HOLD sent; commands refused until activate() or reset()
    ESTOP       a stop         from the PC (confirmed, retried) or the operator; released by
                               reset_emergency_stop() per the source's rule
    CLOSED      close()        deactivate, PcHeartbeat STOPPING, stop the threads, bus down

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
from typing import Any, NoReturn

import can
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexgrip.backends.base import Backend, GripperState, HardwareError
from dexgrip.backends.can.imu import CanBusImu, ImuSample, ImuSource, NoImu
from dexgrip.backends.can.postures import model_postures
from dexgrip.backends.can.protocol import (
    AGE_SCALE,
    COUNTER_NONE,
    FINGER_FEEDBACK_IDS,
    HARDWARE_FAULTS,
    POSITION_MAX,
    POSITION_MIN,
    PROTOCOL_VERSION,
    Codec,
    ControllerState,
    EStopAction,
    EStopReason,
    EStopSource,
    Fault,
    FingerStatus,
    FrameId,
    MalformedFrame,
    Mode,
    ProtocolError,
    counter_next,
    enum_member,
    rolling_next,
)
from dexgrip.backends.can.recording import SessionRecorder
from dexgrip.backends.can.safety import Safety, SafetyMachine, StopLatched
from dexgrip.constants import ACTOR_NAMES, ACTORS_PER_FINGER, N_ACTORS, N_FINGERS

log = logging.getLogger(__name__)

#: Default actor limits, radians, per finger (actor 1 lateral +-14 deg, 2 swing +-16 deg,
#: 3 bend 0..56 deg): the actuator ranges of the shipped model (a test keeps them equal).
#: Configure the real gripper's own with ``actor_low=`` / ``actor_high=``.
DEFAULT_ACTOR_LOW = tuple(math.radians(d) for d in (-14.0, -16.0, 0.0)) * N_FINGERS
DEFAULT_ACTOR_HIGH = tuple(math.radians(d) for d in (14.0, 16.0, 56.0)) * N_FINGERS

#: CommandAge is sent rounded to AGE_SCALE: a command is in force from one period less this.
_AGE_ROUNDING = AGE_SCALE / 2
_NOT_ACTIVE_STATES = (ControllerState.BOOT, ControllerState.READY, ControllerState.RESETTING)
_HOLDING_STATES = (ControllerState.HOLD, ControllerState.FAULT, ControllerState.ESTOP)


@dataclass(frozen=True)
class CanBackendConfig:
    """Settings of :class:`CanBackend` (seconds are wall-clock unless noted)."""

    control_period: float = 0.2  # controller seconds one advance() lasts
    actor_low: tuple[float, ...] = DEFAULT_ACTOR_LOW  # rad, (12,), position limits
    actor_high: tuple[float, ...] = DEFAULT_ACTOR_HIGH  # rad, (12,)
    max_step: float = 0.5  # rad per actor per control cycle (rate limit); inf disables
    min_command_interval: float = 0.02  # command sets closer than this wait for advance()
    feedback_timeout: float = 0.5  # longest gap between ControllerStatus frames
    echo_timeout: float = 0.5  # longest wait for the counter echo of a command
    cycle_timeout: float | None = None  # longest advance(); None = max(5, 20 * control_period)
    connect_timeout: float = 2.0  # wait for the first controller heartbeat
    boot_timeout: float = 5.0  # wait for the controller to leave BOOT
    reset_timeout: float = 10.0  # wait for a posture reset to finish
    reset_resend: float = 0.5  # re-send a ResetRequest the controller shows no sign of
    reset_tolerance: float = 0.15  # rad: every actor this close to the posture after a reset
    imu_timeout: float = 0.5  # oldest acceptable IMU sample at a reading
    require_imu: bool = True  # no (fresh) IMU sample is an error; else orientation is NaN
    heartbeat_period: float = 0.1  # PC heartbeat period
    retransmit: int = 3  # re-sends per cycle of a finger command frame the controller missed
    estop_retry: float = 0.05  # re-send the PC's stop when not confirmed within this
    estop_confirm_timeout: float = 0.5  # error when the controller never confirms the stop
    auto_activate: bool = True  # reset() activates the backend
    #: Posture name -> the 12 targets (rad) the controller holds after a reset to it: checked
    #: after a reset and kept by the activation. None = the model's keyframes
    #: (:func:`~dexgrip.backends.can.postures.model_postures`).
    postures: Mapping[str, tuple[float, ...]] | None = None

    def resolved_cycle_timeout(self) -> float:
        """``cycle_timeout`` with its default filled in, seconds."""
        if self.cycle_timeout is not None:
            return self.cycle_timeout
        return max(5.0, 20.0 * self.control_period)

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first setting that is not a usable value."""
        for name in (
            "control_period",
            "min_command_interval",
            "feedback_timeout",
            "echo_timeout",
            "connect_timeout",
            "boot_timeout",
            "reset_timeout",
            "reset_resend",
            "reset_tolerance",
            "imu_timeout",
            "heartbeat_period",
            "estop_retry",
            "estop_confirm_timeout",
            *(("cycle_timeout",) if self.cycle_timeout is not None else ()),
        ):
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and math.isfinite(value)
            ok = ok and (value >= 0 if name == "min_command_interval" else value > 0)
            if not ok:
                raise ValueError(
                    f"{name} must be a finite number of seconds > 0, got {value!r}"
                    if name != "reset_tolerance"
                    else f"reset_tolerance must be a finite angle > 0 rad, got {value!r}"
                )
        if not (isinstance(self.max_step, (int, float)) and self.max_step > 0):
            raise ValueError(f"max_step must be > 0 rad (inf disables), got {self.max_step!r}")
        if not (isinstance(self.retransmit, int) and self.retransmit >= 0):
            raise ValueError(f"retransmit must be an int >= 0, got {self.retransmit!r}")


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


@dataclass(frozen=True)
class _ClosedBurst:
    """The finger frames as a ControllerStatus frame (the end of a burst) found them.

    ``bursts``: status frames received by then; ``echoes``: each finger's latest CounterEcho;
    ``after_echo``: the status CounterEcho each finger's frame came after; ``complete``: every
    finger sent a frame since the status frame before.
    """

    bursts: int
    echoes: tuple[int, ...]
    after_echo: tuple[int | None, ...]
    complete: bool

    def echo(self, counter: int) -> bool:
        """Whether every finger of this complete burst echoed ``counter``."""
        return self.complete and all(e == counter for e in self.echoes)


class CanBackend(Backend):
    """The gripper over CAN, per the contract in ``gripper.dbc`` (see ``docs/can_protocol.md``).

    Configured like python-can: ``CanBackend(interface="socketcan", channel="can0",
    bitrate=500_000)``, or ``CanBackend(bus=existing_bus)`` (that bus is not shut down on close).
    Any :class:`CanBackendConfig` field may be given as a keyword (``control_period=0.2``).

    Args:
        imu: where the ball orientation comes from; default :class:`CanBusImu` (IMU frames on the
            bus, as the simulated controller sends them); a :class:`SerialImu` on hardware;
            :class:`NoImu` (with ``require_imu=False``) to run without one. The backend starts
            it and closes it on :meth:`close`.
        record: path of a ``.blf`` / ``.asc`` log of every frame sent and received.
        dbc: another DBC file (must be protocol version 2.x).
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
        cfg.validate()
        self.config = cfg
        self.control_period = float(cfg.control_period)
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
        if isinstance(imu, NoImu) and cfg.require_imu:
            raise ValueError("imu=NoImu() needs require_imu=False (the orientation reads NaN)")
        if cfg.postures is None:
            self._postures: dict[str, NDArray[np.float64]] = {
                k: np.asarray(v, dtype=np.float64) for k, v in model_postures().items()
            }
        else:
            self._postures = {k: np.asarray(v, dtype=np.float64) for k, v in cfg.postures.items()}

        self.codec = Codec(dbc)
        self._clock = clock
        self._cond = threading.Condition()
        self._send_lock = threading.Lock()
        self._hb_lock = threading.Lock()
        self.stats: Counter[str] = Counter()
        self.safety = SafetyMachine()
        self._rx_error: BaseException | None = None
        self._counter = COUNTER_NONE
        self._just_reset = False  # the current counter is a confirmed reset's
        self._step = 0
        self._targets = np.zeros(N_ACTORS)
        self._cycle_base = np.zeros(N_ACTORS)  # targets in force at the start of this cycle
        self._sent = False  # the current targets were sent with the current counter
        self._last_set_time = -math.inf
        # feedback, written by the receive thread
        self._positions = np.full(N_ACTORS, np.nan)
        self._finger_echo = [-1] * N_FINGERS
        self._finger_burst = [-1] * N_FINGERS
        # CounterEcho of the last status frame before each finger's latest frame (reset checks)
        self._finger_after_echo: list[int | None] = [None] * N_FINGERS
        self._finger_status = [0] * N_FINGERS
        self._bursts = 0  # ControllerStatus frames received (duplicates not counted)
        self._fingers_since_status = 0
        # the fingers as the latest status frame found them (later finger frames do not change
        # it): waits judge a burst by this, not by frames that already belong to the next one
        self._last_burst: _ClosedBurst | None = None
        self._status: dict[str, float] | None = None
        self._status_time = -math.inf
        self._reading_time = 0.0
        self._ctrl_heartbeat: dict[str, float] | None = None
        self._ctrl_heartbeat_time = -math.inf
        self._boot_id: int | None = None
        self._controller_change: str | None = None  # reboot / version change seen
        self._ctrl_heartbeats = 0  # ControllerHeartbeat frames received
        self._status_heartbeats = 0  # ... of them before the latest ControllerStatus
        self._status_echoed = False  # a status echoed a counter since the boot id was adopted
        # a status hinted at a reboot (echo back to 0): the heartbeats seen by then; re-activate
        # only after a later heartbeat has told the boot id (frames of one node keep their order)
        self._reboot_hint: int | None = None
        self.controller_version: tuple[int, int] | None = None
        self._pc_hb_counter = 0
        self._estop_counter = 0
        self._releasing = False  # the PC is releasing its own stop: heartbeat says HOLD

        self.imu: ImuSource = CanBusImu() if imu is None else imu
        self._bus_imu = self.imu if isinstance(self.imu, CanBusImu) else None

        self._recorder: SessionRecorder | None = None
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
        return self.safety.state is Safety.ACTIVE

    @property
    def _closed(self) -> bool:
        return self.safety.state is Safety.CLOSED

    def activate(self, targets: ArrayLike | None = None) -> GripperState:
        """Start commanding without a jump: the first command holds the gripper where it is.

        That is the measured positions, or ``targets`` (rad) when the caller knows what the
        controller already holds (after :meth:`reset`: the posture's targets), rate limited to
        ``max_step`` from the measured positions. Sent with ``FaultReset=1`` (the activation:
        READY/HOLD/FAULT -> ACTIVE); after a confirmed reset it re-uses the reset's counter, so a
        lock-step controller does not advance. Returns once all fingers echo it and the
        controller reports ACTIVE. Clears a PC-side hold and, in the controller, latched faults
        whose cause is gone; an emergency stop needs :meth:`reset_emergency_stop` first. A
        rebooted controller is accepted here (its new boot id becomes the current one).
        """
        self._check_open()
        self._raise_if_estop()
        self._accept_controller_change()
        cfg = self.config
        try:
            self._wait_out_boot("activate")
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
                measured = self._positions.copy()
                bursts = self._bursts
                reuse = (
                    self._just_reset
                    and self._status is not None
                    and int(self._status["CounterEcho"]) == self._counter
                )
            first = measured if targets is None else self.validate_targets(targets)
            first = self._limit(first, measured)
            self._targets = np.clip(first, self.actor_low, self.actor_high)
            self._cycle_base = self._targets.copy()
            if not reuse:
                self._counter = counter_next(self._counter)
            self._just_reset = False
            self.safety.to(Safety.ACTIVE)
            self._send_command(fault_reset=True)
            counter = self._counter
            timeout = cfg.feedback_timeout + cfg.echo_timeout
            with self._cond:
                ok = self._cond.wait_for(
                    lambda: (
                        self._rx_error is not None
                        or self.safety.state is Safety.ESTOP
                        or self._controller_change is not None
                        or self._activation_refused(counter, bursts) is not None
                        or (
                            self._last_burst is not None
                            and self._last_burst.bursts > bursts
                            and self._last_burst.echo(counter)
                            and self._status is not None
                            and int(self._status["State"]) == ControllerState.ACTIVE
                        )
                    ),
                    timeout=timeout,
                )
                self._raise_if_rx_error()
                self._raise_if_estop()
                self._raise_if_controller_changed()
                refused = self._activation_refused(counter, bursts)
                if refused is not None:
                    raise HardwareError(refused)
                if not ok:
                    quiet = [f + 1 for f in range(N_FINGERS) if self._finger_echo[f] != counter]
                    raise HardwareError(
                        f"controller did not acknowledge activation (counter {counter}) within "
                        f"{timeout} s (fingers not echoing it: {quiet or 'none'}; "
                        f"{self._describe_status()})"
                    )
            self._sent = False
            return self.read()
        except BaseException as exc:
            self._enter_hold(_why(exc))
            raise

    def deactivate(self) -> None:
        """Stop commanding: Mode=IDLE, the controller holds the targets in force.

        A hold or a latched stop stays latched (only activate()/reset() or
        reset_emergency_stop() leave them).
        """
        if self.safety.state is Safety.ACTIVE:
            try:
                self.safety.to(Safety.CONFIGURED)
            except StopLatched:  # a stop latched meanwhile is stronger than IDLE
                return
            try:
                self._send_command(mode=Mode.IDLE, hold_on_error=False)
            except HardwareError as exc:
                log.warning("deactivate could not reach the controller: %s", exc)

    def close(self) -> None:
        """Deactivate, send PcHeartbeat STOPPING, stop the heartbeat thread, the Notifier, the
        IMU, then the bus. Idempotent."""
        if self._closed:
            return
        try:
            self.deactivate()
        finally:
            with self._hb_lock:
                self.safety.to(Safety.CLOSED)
            if self.bus is not None and self._hb_thread is not None:
                try:
                    self._send_heartbeat()  # STOPPING
                except HardwareError:
                    pass
            self._hb_stop.set()
            if self._hb_thread is not None:
                self._hb_thread.join(timeout=2.0)
                self._hb_thread = None
            if self._notifier is not None:
                self._notifier.stop(timeout=2.0)
                self._notifier = None
            self.imu.close()
            if self._recorder is not None:
                self._recorder.stop()
                self._recorder = None
            if self._own_bus and self.bus is not None:
                self.bus.shutdown()
            self.bus = None

    # --- Backend interface ----------------------------------------------------------------
    def posture_targets(self, posture: str) -> NDArray[np.float64] | None:
        """The targets of ``posture`` (``CanBackendConfig.postures``, else the model's)."""
        self.check_posture(posture)
        held = self._postures.get(posture)
        return None if held is None else held.copy()

    def reset(
        self,
        posture: str = "rest",
        *,
        ball_quat: ArrayLike | None = None,
        seed: int | None = None,
    ) -> GripperState:
        """Ask the controller to move to ``posture`` and wait until it is done.

        Waits out a controller in BOOT (``boot_timeout``), re-sends a request the controller
        shows no sign of (``reset_resend``), takes the reset as done when ``CounterEcho`` shows
        it in READY, and then checks that every actor is within ``reset_tolerance`` of the
        posture (waiting while it still moves, up to ``reset_timeout``): a reset echoed early or
        blocked ends in a :class:`HardwareError`, never in a silent wrong posture.

        ``ball_quat`` and ``seed`` go to the controller (a simulated one resets its ball and
        noise; the real PLC ignores them: the operator places the ball). Activates the backend
        when ``auto_activate`` (the default); clears a PC-side hold, not an emergency stop.
        """
        self.check_posture(posture)
        self._check_open()
        self._raise_if_estop()
        self._accept_controller_change()
        self.deactivate()
        cfg = self.config
        try:
            self._wait_out_boot(f"reset to {posture!r}")
            self.safety.to(Safety.CONFIGURED)
            self._counter = counter_next(self._counter)
            counter = self._counter
            self._just_reset = False
            deadline = time.monotonic() + cfg.reset_timeout

            def send_request() -> None:
                if ball_quat is not None:
                    self._send(self.codec.reset_quat(ball_quat))
                self._send(
                    self.codec.reset_request(
                        posture, counter, seed=seed, has_quat=ball_quat is not None
                    )
                )

            first_sent = self._clock()
            send_request()
            sent_at = time.monotonic()
            with self._cond:
                while True:
                    self._raise_if_rx_error()
                    self._raise_if_estop()
                    st = self._status
                    if (
                        st is not None
                        and self._status_time > first_sent + 0.2  # the request has been seen
                        and int(st["State"]) == ControllerState.FAULT
                    ):
                        raise HardwareError(
                            f"reset to {posture!r} refused: controller fault: "
                            f"{_fault_names(int(st['Faults']))} still present; "
                            f"{_fault_fix(Fault(int(st['Faults']) & HARDWARE_FAULTS))}"
                        )
                    if (
                        st is not None
                        and int(st["CounterEcho"]) == counter
                        and int(st["State"]) == ControllerState.READY
                        and self._last_burst is not None
                        and self._last_burst.complete
                        # fingers sent after the reset: received after a status that echoed it
                        and all(e == counter for e in self._last_burst.after_echo)
                    ):
                        break
                    now = time.monotonic()
                    remaining = deadline - now
                    if remaining <= 0:
                        raise HardwareError(
                            f"reset to {posture!r} not confirmed within {cfg.reset_timeout} s "
                            f"(controller status: {self._describe_status()})"
                        )
                    busy = st is not None and (
                        int(st["CounterEcho"]) == counter
                        or int(st["State"]) == ControllerState.RESETTING
                    )
                    if not busy and now - sent_at >= cfg.reset_resend:
                        self.stats["reset_resends"] += 1
                        send_request()
                        sent_at = now
                    self._cond.wait(timeout=min(remaining, 0.02))
                self._check_posture_reached(posture, deadline)
            self._just_reset = True
        except BaseException as exc:
            if not isinstance(exc, HardwareError):
                self._enter_hold(_why(exc))
            raise
        self._step = 0
        if cfg.auto_activate:
            state = self.activate(self._postures.get(posture))
            self._step = 0
            return replace(state, step=0)
        return self.read()

    def command(self, targets: ArrayLike) -> NDArray[np.float64]:
        """Set the 12 targets (rad): clipped to the limits, then rate limited to ``max_step``
        per actor from the targets in force at the start of this control cycle (however often
        it is called); sent now, or by :meth:`advance` when the last set went out less than
        ``min_command_interval`` ago. Returns what is sent.

        Wrong shape / NaN / inf raise ``ValueError`` and change nothing.
        """
        clipped = self.validate_targets(targets)
        self._check_can_command()
        limited = self._limit(clipped, self._cycle_base)
        if np.any(limited != clipped):
            self.stats["rate_limited_commands"] += 1
        try:
            self._targets = limited
            if self._clock() - self._last_set_time < self.config.min_command_interval:
                self._sent = False  # advance() sends the newest targets
                self.stats["deferred_sets"] += 1
            else:
                self._counter = counter_next(self._counter)
                self._send_command()
        except BaseException as exc:  # Ctrl-C included: hold, then let it propagate
            self._enter_hold(_why(exc))
            raise
        return limited.copy()

    def advance(self) -> GripperState:
        """Wait until the current command has been in force for one control period.

        Sends the current targets with a new counter if they are not on the wire yet. Raises
        :class:`HardwareError` on stale feedback, a counter that is not echoed, lost frames, a
        controller hold/fault/e-stop/reboot, a stale IMU or a bus error; after any error
        (Ctrl-C included) the backend holds.
        """
        self._check_can_command()
        try:
            if not self._sent:
                self._counter = counter_next(self._counter)
                self._send_command()
            self._sent = False
            state = self._wait_cycle(self._counter)
        except BaseException as exc:
            self._enter_hold(_why(exc))
            raise
        self._cycle_base = self._targets.copy()
        return state

    def _wait_cycle(self, counter: int) -> GripperState:
        cfg = self.config
        start = time.monotonic()
        deadline = start + cfg.resolved_cycle_timeout()
        retries = [0] * N_FINGERS
        retried_burst = -1
        with self._cond:
            first_burst = self._bursts
            while True:
                self._raise_if_rx_error()
                self._raise_if_estop()
                self._raise_if_controller_changed()
                now = time.monotonic()
                st = self._status
                self._raise_if_hardware_fault()
                # the status, if it echoes this command's counter
                echoing = st if st is not None and int(st["CounterEcho"]) == counter else None
                if echoing is not None:
                    self._raise_if_controller_holds(echoing)
                if self._reboot_hint is not None:  # echo 0 = nothing received since boot
                    self._raise_controller_left(
                        "controller left ACTIVE without being told (it echoes counter 0: "
                        "nothing received since boot): rebooted; call reset() to re-activate"
                    )
                if (
                    echoing is not None
                    and float(echoing["CommandAge"]) >= cfg.control_period - _AGE_ROUNDING
                ):
                    burst = self._bursts
                    missing = [
                        f
                        for f in range(N_FINGERS)
                        if self._finger_echo[f] != counter or self._finger_burst[f] != burst
                    ]
                    if not missing:
                        break
                    # a finger frame in this burst that echoes an old counter: command lost
                    lost = [
                        f
                        for f in missing
                        if self._finger_burst[f] == burst and self._finger_echo[f] != counter
                    ]
                    for f in missing:
                        gap = burst - max(self._finger_burst[f], first_burst)
                        if f not in lost and gap > cfg.retransmit:
                            raise HardwareError(
                                f"no FingerFeedback{f + 1} frame in the last {gap} bursts: "
                                f"feedback frames of finger {f + 1} are lost"
                            )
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
                        f"{cfg.feedback_timeout} s); is the controller running?"
                    )
                if echoing is None and now - start > cfg.echo_timeout:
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
        return self.read()

    def read(self) -> GripperState:
        """The latest reading (no waiting): with the controller's fault bits and per-finger
        status; ``ball_height`` is NaN while the IR sensor is faulty. Raises HardwareError for
        a stale IMU."""
        self._check_open()
        sample = self._fresh_imu()
        with self._cond:
            st = self._status
            faults = 0 if st is None else int(st["Faults"])
            height = math.nan if st is None or faults & Fault.IR_SENSOR else float(st["IrHeight"])
            positions = self._positions.copy()
            finger_status = tuple(self._finger_status)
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
            faults=faults,
            finger_status=finger_status,
        )

    # --- emergency stop -------------------------------------------------------------------
    @property
    def emergency_stopped(self) -> str | None:
        """Why the emergency stop is latched, or None."""
        return self.safety.reason if self.safety.state is Safety.ESTOP else None

    def emergency_stop(self, reason: EStopReason = EStopReason.USER) -> None:
        """Stop now, confirmed: latch ESTOP here (the heartbeat reports it at once), send the
        stop frame and re-send it every ``estop_retry`` until the controller reports ESTOP.

        Raises :class:`HardwareError` when the controller has not confirmed within
        ``estop_confirm_timeout``: then cut the power or press the stop button.
        """
        self._check_open()
        with self._hb_lock:
            self.safety.to(
                Safety.ESTOP, f"emergency stop by the PC ({reason.name.lower()})", EStopSource.PC
            )
        cfg = self.config
        start = time.monotonic()
        self._safe_heartbeat()
        frames = 0
        while True:
            sent_at = self._clock()
            try:
                self._send(
                    self.codec.emergency_stop(
                        EStopAction.STOP, EStopSource.PC, reason, self._estop_counter
                    )
                )
                frames += 1
            except HardwareError as exc:
                log.warning("emergency stop frame not sent: %s", exc)
            self._estop_counter = rolling_next(self._estop_counter)

            def stopped(t: float = sent_at) -> bool:
                return (
                    self._status_time > t
                    and self._status is not None
                    and int(self._status["State"]) == ControllerState.ESTOP
                )

            with self._cond:
                ok = self._cond.wait_for(stopped, timeout=cfg.estop_retry)
            if ok:
                self.stats["estop_frames"] += frames
                return
            if time.monotonic() - start >= cfg.estop_confirm_timeout:
                self.stats["estop_unconfirmed"] += 1
                raise HardwareError(
                    f"emergency stop not confirmed by the controller: {frames} EmergencyStop "
                    f"frames in {time.monotonic() - start:.2f} s, it reports "
                    f"{self._describe_status()}; cut the power or press the stop button"
                )

    def reset_emergency_stop(self, timeout: float = 2.0) -> None:
        """Release a latched emergency stop (explicitly), per the rule of its source.

        A stop from the PC is released here: the heartbeat stops reporting ESTOP, an
        ``EmergencyStop`` RESET frame is sent (re-sent every 0.1 s) until the controller reports
        READY without the EMERGENCY_STOP fault. A stop from the operator or the controller can
        only be released at the gripper (a local reset): until then this raises
        :class:`HardwareError`; once the controller has left ESTOP it clears the PC's latch.
        The backend is then configured but not active: call :meth:`reset` or :meth:`activate`.
        """
        if not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"timeout must be a finite number of seconds > 0, got {timeout!r}")
        self._check_open()
        called = self._clock()
        with self._cond:  # decide on a status sent after this call, not an older one
            self._cond.wait_for(
                lambda: self._status_time > called, timeout=self.config.feedback_timeout
            )
            st = self._status
            ctrl_stopped = st is not None and (
                int(st["State"]) == ControllerState.ESTOP
                or bool(int(st["Faults"]) & Fault.EMERGENCY_STOP)
            )
            ctrl_source = (
                EStopSource.NONE if st is None else enum_member(EStopSource, st["StopSource"])
            )
        if self.safety.state is not Safety.ESTOP and not ctrl_stopped:
            return
        source = ctrl_source if ctrl_stopped else self.safety.stop_source
        if not ctrl_stopped:  # the controller already left ESTOP (a local reset)
            with self._hb_lock:
                self.safety.release()
            return
        if source is not EStopSource.PC:
            raise HardwareError(
                f"the emergency stop from the {source.name.lower()} can only be released at the "
                "gripper: reset it locally at the controller, then call reset_emergency_stop() "
                "again"
            )
        start = time.monotonic()
        with self._hb_lock:
            self._releasing = True
        try:
            self._safe_heartbeat()  # HOLD, not ESTOP: the controller must not re-latch
            while True:
                sent_at = self._clock()
                self._send(
                    self.codec.emergency_stop(
                        EStopAction.RESET, EStopSource.PC, EStopReason.NONE, self._estop_counter
                    )
                )
                self._estop_counter = rolling_next(self._estop_counter)

                def released(t: float = sent_at) -> bool:
                    return (
                        self._status_time > t
                        and self._status is not None
                        and int(self._status["State"]) == ControllerState.READY
                        and not int(self._status["Faults"]) & Fault.EMERGENCY_STOP
                    )

                with self._cond:
                    ok = self._cond.wait_for(released, timeout=0.1)
                if ok:
                    break
                if time.monotonic() - start >= timeout:
                    raise HardwareError(
                        f"emergency stop not released by the controller within {timeout} s "
                        f"(needs READY without the EMERGENCY_STOP fault; "
                        f"{self._describe_status()})"
                    )
            with self._hb_lock:
                self.safety.release()
        finally:
            with self._hb_lock:
                self._releasing = False

    # --- internals: sending ---------------------------------------------------------------
    def _send(self, msg: can.Message) -> None:
        if self.bus is None:
            raise HardwareError("the CAN backend is closed")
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

    def _send_command(
        self, mode: Mode = Mode.POSITION, fault_reset: bool = False, hold_on_error: bool = True
    ) -> None:
        """Send one command set (4 frames, the current counter). A send error part-way latches
        a hold: the fingers before it have the new targets, the others the old."""
        self._last_set_time = self._clock()
        for f in range(N_FINGERS):
            try:
                self._send_finger(f, mode, fault_reset)
            except HardwareError as exc:
                if not hold_on_error:
                    raise
                if f == 0:
                    why = f"command set {self._counter} not sent: {exc}"
                else:
                    why = (
                        f"command set {self._counter} incomplete: fingers 1-{f} got it, "
                        f"FingerCommand{f + 1}-{N_FINGERS} not sent: {exc}"
                    )
                self._enter_hold(why)
                raise HardwareError(why) from exc
        self._sent = mode == Mode.POSITION

    def _send_heartbeat(self) -> None:
        state = self.safety.heartbeat_state
        if self._releasing and state.name == "ESTOP":
            state = type(state).HOLD
        self._send(self.codec.pc_heartbeat(state, self._pc_hb_counter, self.control_period))
        self._pc_hb_counter = rolling_next(self._pc_hb_counter)

    def _safe_heartbeat(self) -> None:
        with self._hb_lock:
            try:
                self._send_heartbeat()
            except HardwareError as exc:
                log.debug("PC heartbeat not sent: %s", exc)

    def _heartbeat_loop(self) -> None:
        period = self.config.heartbeat_period
        while not self._hb_stop.is_set():
            with self._hb_lock:
                if self._closed:
                    return
                try:
                    self._send_heartbeat()
                except HardwareError as exc:
                    log.debug("PC heartbeat not sent: %s", exc)
            if self._hb_stop.wait(period):
                return

    def _enter_hold(self, why: str) -> None:
        """Safe hold after an error: ask the controller to hold, refuse commands until
        activate() or reset(). A latched stop or a closed backend stays as it is."""
        state = self.safety.hold(why)
        if state is None:  # a latched stop or a closed backend stays as it is
            return
        self.stats["holds"] += 1
        if state is Safety.ACTIVE and self.bus is not None:
            try:
                self._send_command(mode=Mode.HOLD, hold_on_error=False)
            except HardwareError:
                pass

    def _limit(
        self, targets: NDArray[np.float64], base: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        step = self.config.max_step
        if not math.isfinite(step):
            return targets.copy()
        ok = np.isfinite(base)
        return np.where(ok, np.clip(targets, base - step, base + step), targets)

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
                self._last_burst = _ClosedBurst(
                    self._bursts,
                    tuple(self._finger_echo),
                    tuple(self._finger_after_echo),
                    all(b == self._bursts for b in self._finger_burst),
                )
                self._fingers_since_status = 0
                self._status = s
                self._status_time = now
                self._status_heartbeats = self._ctrl_heartbeats
                if int(s["CounterEcho"]) != COUNTER_NONE:
                    self._status_echoed = True
                elif (
                    self._status_echoed
                    and self._reboot_hint is None
                    and not self._controller_change
                ):
                    # echo 0 = nothing received since boot: the controller restarted
                    self._reboot_hint = self._ctrl_heartbeats
                if int(s["State"]) == ControllerState.ESTOP:
                    src = enum_member(EStopSource, s["StopSource"])
                    self._latch_stop(f"emergency stop latched in the controller ({src.name})", src)
            elif fid == FrameId.CONTROLLER_HEARTBEAT:
                self._ctrl_heartbeats += 1
                self._on_controller_heartbeat(s)
                self._ctrl_heartbeat = s
                self._ctrl_heartbeat_time = now
            elif fid == FrameId.EMERGENCY_STOP:
                if int(s["Action"]) == EStopAction.STOP:
                    src = enum_member(EStopSource, s["Source"])
                    why = _name(EStopReason, s["Reason"])
                    self._latch_stop(f"emergency stop from the {src.name.lower()} ({why})", src)
            elif self._bus_imu is not None and fid in _IMU_HANDLERS:
                _IMU_HANDLERS[fid](self._bus_imu, s, now)
            else:
                self.stats["ignored"] += 1
            self._cond.notify_all()

    def _latch_stop(self, why: str, source: EStopSource) -> None:
        if self.safety.state in (Safety.ESTOP, Safety.CLOSED) or self._releasing:
            return
        self.safety.to(Safety.ESTOP, why, source)

    def _on_controller_heartbeat(self, s: dict[str, float]) -> None:
        if self._boot_id is None or self._controller_change is not None:
            return
        version = (int(s["VersionMajor"]), int(s["VersionMinor"]))
        boot = int(s["BootId"])
        if version != self.controller_version:
            old = self.controller_version
            assert old is not None
            self._controller_change = (
                f"controller restarted as CAN protocol {version[0]}.{version[1]} "
                f"(was {old[0]}.{old[1]})"
            )
        elif boot != self._boot_id:
            self._controller_change = f"controller rebooted (boot id {self._boot_id} -> {boot})"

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
            self._adopt_heartbeat(hb)

    def _adopt_heartbeat(self, hb: dict[str, float]) -> None:
        version = (int(hb["VersionMajor"]), int(hb["VersionMinor"]))
        if version[0] != PROTOCOL_VERSION[0]:
            raise HardwareError(
                f"controller speaks CAN protocol {version[0]}.{version[1]}, dexgrip speaks "
                f"{PROTOCOL_VERSION[0]}.{PROTOCOL_VERSION[1]}: update the PLC program or dexgrip"
            )
        self.controller_version = version
        self._boot_id = int(hb["BootId"])
        self._controller_change = None
        self._reboot_hint = None
        self._status_echoed = False

    def _accept_controller_change(self) -> None:
        """activate()/reset() after a reboot: adopt the new boot id (refuse another version).

        After a hint of a reboot in the status (echo back to 0), first waits for a heartbeat
        received after it, so that the boot id and version compared are the new ones."""
        with self._cond:
            if self._reboot_hint is not None:
                self._await_heartbeat_after(self._reboot_hint, "re-activate")
                if self._controller_change is None:  # echo 0 but the same BootId
                    log.warning("controller echoes counter 0 but kept BootId %s", self._boot_id)
                    self._reboot_hint = None
                    self._status_echoed = False
            if self._controller_change is None or self._ctrl_heartbeat is None:
                return
            log.warning("%s: re-activating", self._controller_change)
            self.stats["controller_changes"] += 1
            self._adopt_heartbeat(self._ctrl_heartbeat)
            # feedback from before the reboot must not count
            self._finger_echo = [-1] * N_FINGERS
            self._last_burst = None
            self._just_reset = False

    def _await_heartbeat_after(self, seen: int, what: str) -> None:
        """Called under ``_cond``: wait (``connect_timeout``) for a ControllerHeartbeat after
        the first ``seen`` ones; it was sent after every frame received before it."""
        timeout = self.config.connect_timeout
        ok = self._cond.wait_for(
            lambda: self._rx_error is not None or self._ctrl_heartbeats > seen, timeout=timeout
        )
        self._raise_if_rx_error()
        if not ok:
            raise HardwareError(
                f"cannot {what}: the controller left ACTIVE (a restart?), and no "
                f"ControllerHeartbeat came since to tell its BootId within {timeout} s"
            )

    def _wait_out_boot(self, what: str) -> None:
        timeout = self.config.boot_timeout

        def booting() -> bool:
            hb, st = self._ctrl_heartbeat, self._status
            return (hb is not None and int(hb["State"]) == ControllerState.BOOT) or (
                st is not None and int(st["State"]) == ControllerState.BOOT
            )

        with self._cond:
            if not booting():
                return
            self.stats["boot_waits"] += 1
            ok = self._cond.wait_for(
                lambda: self._rx_error is not None or not booting(), timeout=timeout
            )
            self._raise_if_rx_error()
            if not ok:
                raise HardwareError(
                    f"cannot {what}: the controller is still in BOOT after {timeout} s "
                    "(boot_timeout); is its program starting?"
                )

    def _check_posture_reached(self, posture: str, deadline: float) -> None:
        """Called under ``_cond`` after the reset's echo: wait for a burst with every actor
        within ``reset_tolerance`` of the posture's targets."""
        targets = self._postures.get(posture)
        if targets is None:
            return
        tol = self.config.reset_tolerance
        seen = self._bursts
        while True:
            err = np.abs(self._positions - targets)
            if np.all(err <= tol):
                return
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                i = int(np.nanargmax(err))
                raise HardwareError(
                    f"reset to {posture!r} echoed by the controller, but {ACTOR_NAMES[i]} is "
                    f"{err[i]:.3f} rad from the posture ({self._positions[i]:.4f} rad, target "
                    f"{targets[i]:.4f}; limit reset_tolerance = {tol} rad) after "
                    f"{self.config.reset_timeout} s: the ball or an obstacle is in the way, or "
                    "the controller echoed the reset before finishing it"
                )
            self._cond.wait(timeout=min(remaining, 0.02))
            if self._bursts != seen:
                seen = self._bursts
                self.stats["reset_settle_bursts"] += 1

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
        state = self.safety.state
        if state is Safety.HOLD:
            raise HardwareError(
                f"backend holds after an earlier error ({self.safety.reason}); "
                "call activate() or reset()"
            )
        if state is not Safety.ACTIVE:
            raise HardwareError("backend is not active; call reset() or activate() first")
        try:
            self._raise_if_controller_changed()
        except HardwareError as exc:
            self._enter_hold(str(exc))
            raise

    def _raise_if_estop(self) -> None:
        if self.safety.state is Safety.ESTOP:
            raise HardwareError(
                f"{self.safety.reason} is latched; call reset_emergency_stop() explicitly, "
                "then reset()"
            )

    def _raise_if_rx_error(self) -> None:
        if self._rx_error is not None:
            raise HardwareError(f"bus error in the receive thread: {self._rx_error!r}")

    def _raise_if_controller_changed(self) -> None:
        change = self._controller_change
        if change is not None:
            raise HardwareError(
                f"{change}: it lost the activation and may hold other targets; "
                "call reset() (or activate()) to re-activate"
            )

    def _raise_if_hardware_fault(self) -> None:
        bad = [
            f + 1 for f in range(N_FINGERS) if self._finger_status[f] & FingerStatus.ENCODER_FAULT
        ]
        if bad:
            raise HardwareError(
                f"encoder fault on finger {', '.join(map(str, bad))} (FingerFeedback Status "
                "ENCODER_FAULT); the gripper holds; check the encoder cable, then activate()"
            )
        st = self._status
        if st is not None:
            faults = Fault(int(st["Faults"]) & HARDWARE_FAULTS)
            if faults:
                raise HardwareError(
                    f"controller fault: {_fault_names(int(faults))} "
                    f"({ControllerState(int(st['State'])).name}); the gripper holds; "
                    f"{_fault_fix(faults)}"
                )

    def _activation_refused(self, counter: int, bursts: int) -> str | None:
        """Why the controller refused the activation, once it has seen it; None otherwise."""
        st = self._status
        if st is None or self._bursts <= bursts or int(st["CounterEcho"]) != counter:
            return None
        state = int(st["State"])
        faults = int(st["Faults"])
        if state == ControllerState.FAULT or faults & HARDWARE_FAULTS:
            return (
                f"activation refused: controller fault: {_fault_names(faults)}; "
                f"{_fault_fix(Fault(faults & HARDWARE_FAULTS))}"
            )
        bad = [
            f + 1 for f in range(N_FINGERS) if self._finger_status[f] & FingerStatus.ENCODER_FAULT
        ]
        if bad:
            return f"activation refused: encoder fault on finger {', '.join(map(str, bad))}"
        return None

    def _raise_if_controller_holds(self, st: dict[str, float]) -> None:
        state = int(st["State"])
        if state in _HOLDING_STATES:
            raise HardwareError(
                f"controller is in {ControllerState(state).name} (faults: "
                f"{_fault_names(int(st['Faults']))}); it holds the last targets"
            )
        if state in _NOT_ACTIVE_STATES:
            self._raise_controller_left(
                f"controller left ACTIVE without being told (it reports "
                f"{ControllerState(state).name}): rebooted or deactivated elsewhere; it ignores "
                "the commands; call reset() to re-activate"
            )

    def _raise_controller_left(self, why: str) -> NoReturn:
        """Called under ``_cond`` when the status shows the controller out of ACTIVE: wait for a
        heartbeat sent after that status, so that a reboot is named by its BootId or version
        (and reset() adopts it) however late the heartbeat comes; then raise."""
        seen = self._status_heartbeats
        self._cond.wait_for(
            lambda: self._rx_error is not None or self._ctrl_heartbeats > seen,
            timeout=self.config.connect_timeout,
        )
        self._raise_if_rx_error()
        if self._ctrl_heartbeats <= seen and self._reboot_hint is None:
            self._reboot_hint = seen  # reset() waits for that heartbeat
        self._raise_if_controller_changed()
        raise HardwareError(why)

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
            f"faults {_fault_names(int(st['Faults']))}"
        )


_FIXES = {
    Fault.PRESSURE_LOW: "restore the supply pressure (>= 2.5 bar)",
    Fault.IR_SENSOR: "check the IR height sensor in the socket",
    Fault.INTERNAL: "restart the controller program",
    Fault.ENCODER: "check the encoder cables",
}


def _fault_names(bits: int) -> str:
    names = [f.name for f in Fault if f.name and bits & f]
    return "+".join(names) if names else "none"


def _fault_fix(faults: Fault) -> str:
    fixes = [fix for f, fix in _FIXES.items() if faults & f]
    return "; ".join(fixes) + ", then activate() or reset()"


def _why(exc: BaseException) -> str:
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted (KeyboardInterrupt)"
    return str(exc) or type(exc).__name__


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
