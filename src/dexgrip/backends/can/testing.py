"""Test helpers for the CAN path without MuJoCo: a tiny kinematic gripper and frame filters."""

from __future__ import annotations

import re
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any

import can
import numpy as np
from can.interfaces.virtual import VirtualBus
from numpy.typing import ArrayLike, NDArray

from dexgrip.backends.base import Backend, GripperState, HardwareError
from dexgrip.backends.can.backend import DEFAULT_ACTOR_HIGH, DEFAULT_ACTOR_LOW, CanBackend
from dexgrip.backends.can.postures import model_postures
from dexgrip.backends.can.protocol import (
    COUNTER_NONE,
    FINGER_COMMAND_IDS,
    FINGER_FEEDBACK_IDS,
    IMU_IDS,
    Codec,
    ControllerState,
    Fault,
    FrameId,
)
from dexgrip.backends.can.safety import FAULT_TABLE, Safety
from dexgrip.backends.can.simulated_controller import SimulatedController
from dexgrip.constants import N_ACTORS, POSTURES
from dexgrip.rotations import euler_to_quat, quat_to_euler


def toy_postures() -> dict[str, NDArray[np.float64]]:
    """Posture targets of the toy gripper, rad: the model's keyframes (as the contract's)."""
    return {k: np.asarray(v, dtype=np.float64) for k, v in model_postures().items()}


class ToyGripper(Backend):
    """A kinematic stand-in for the MuJoCo gripper: actors follow their targets with a first-order
    lag (``alpha`` per control period); the ball height grows with the mean swing actor and its
    yaw with the mean lateral actor. No contact physics; deterministic; thread-unsafe like MuJoCo.
    """

    def __init__(self, control_period: float = 0.2, alpha: float = 0.6) -> None:
        self.control_period = control_period
        self.actor_low = np.asarray(DEFAULT_ACTOR_LOW, dtype=np.float64)
        self.actor_high = np.asarray(DEFAULT_ACTOR_HIGH, dtype=np.float64)
        self.alpha = alpha
        self.postures = POSTURES
        self._pos = np.zeros(N_ACTORS)
        self._targets = np.zeros(N_ACTORS)
        self._yaw = 0.0
        self._quat0 = np.array([1.0, 0.0, 0.0, 0.0])
        self._time = 0.0
        self._step = 0
        self.resets = 0
        self.advances = 0

    def reset(
        self, posture: str = "rest", *, ball_quat: ArrayLike | None = None, seed: int | None = None
    ) -> GripperState:
        self.check_posture(posture)
        self._targets = toy_postures()[posture].copy()
        self._pos = self._targets.copy()
        self._quat0 = (
            np.array([1.0, 0.0, 0.0, 0.0])
            if ball_quat is None
            else np.asarray(ball_quat, dtype=np.float64) / np.linalg.norm(ball_quat)
        )
        self._yaw = 0.0
        self._time = 0.0
        self._step = 0
        self.resets += 1
        return self.read()

    def command(self, targets: ArrayLike) -> NDArray[np.float64]:
        self._targets = self.validate_targets(targets)
        return self._targets.copy()

    def advance(self) -> GripperState:
        before = self._pos.copy()
        self._pos = self._pos + self.alpha * (self._targets - self._pos)
        self._yaw += 0.5 * float(np.mean(self._pos[0::3] - before[0::3]))
        self._time += self.control_period
        self._step += 1
        self.advances += 1
        return self.read()

    def read(self) -> GripperState:
        e0 = quat_to_euler(self._quat0)
        euler = np.array([e0[0], e0[1], e0[2] + self._yaw])
        quat = euler_to_quat(euler)
        return GripperState(
            actor_positions=self._pos.copy(),
            actor_targets=self._targets.copy(),
            ball_height=0.02 + 0.01 * float(np.mean(self._pos[1::3])),
            ball_quat=quat,
            ball_euler=euler,
            gyro=np.zeros(3),
            accel=np.array([0.0, 0.0, 9.81]),
            time=self._time,
            imu_time=self._time,
            step=self._step,
        )


class Switch:
    """A :data:`~dexgrip.backends.can.simulated_controller.FrameFilter` whose behaviour a test
    switches at run time: ``drop`` IDs, ``duplicate`` IDs, ``corrupt`` (callable), or ``silent``.
    Thread-safe; :attr:`seen` counts frames per ID; :attr:`event` is set on the first
    filtered-away frame.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.drop: set[int] = set()
        self.drop_count: int | None = None  # drop only this many frames, then pass
        self.duplicate: set[int] = set()
        self.corrupt: Callable[[can.Message], can.Message | None] | None = None
        self.silent = False
        self.seen: dict[int, int] = {}
        self.event = threading.Event()

    def __call__(self, msg: can.Message) -> Iterable[can.Message]:
        with self._lock:
            self.seen[msg.arbitration_id] = self.seen.get(msg.arbitration_id, 0) + 1
            if self.silent:
                self.event.set()
                return ()
            if msg.arbitration_id in self.drop and (self.drop_count is None or self.drop_count > 0):
                if self.drop_count is not None:
                    self.drop_count -= 1
                self.event.set()
                return ()
            if self.corrupt is not None:
                out = self.corrupt(msg)
                if out is not msg:
                    self.event.set()
                return () if out is None else (out,)
            if msg.arbitration_id in self.duplicate:
                return (msg, msg)
            return (msg,)


class ThreadGuard:
    """Context manager asserting that no thread started inside it is still alive at exit."""

    def __enter__(self) -> ThreadGuard:
        self.before = set(threading.enumerate())
        return self

    def __exit__(self, *exc: object) -> None:
        left = [t.name for t in threading.enumerate() if t not in self.before and t.is_alive()]
        if left:
            raise AssertionError(f"threads left behind: {left}")


def unique_channel(prefix: str = "dexgrip") -> str:
    """A virtual-bus channel name no other test uses."""
    return f"{prefix}-{uuid.uuid4().hex}"


@contextmanager
def sim_rig(
    physics: Backend | None = None,
    *,
    controller: dict[str, Any] | None = None,
    backend: dict[str, Any] | None = None,
    channel: str | None = None,
) -> Iterator[tuple[SimulatedController, CanBackend]]:
    """A started :class:`SimulatedController` over ``physics`` (default :class:`ToyGripper`) and a
    configured :class:`CanBackend` on a fresh virtual channel; both closed at exit."""
    channel = channel or unique_channel()
    ctl = SimulatedController(
        physics if physics is not None else ToyGripper(),
        interface="virtual",
        channel=channel,
        **(controller or {}),
    )
    with ctl:
        be = CanBackend("virtual", channel, **(backend or {}))
        try:
            yield ctl, be
        finally:
            be.close()


class EchoOnArrivalController(SimulatedController):
    """A deliberately non-conforming controller: it echoes a ResetRequest's counter (in READY)
    as soon as the request arrives and only reaches the posture ``move_time`` wall seconds
    later, as a PLC that moves slowly would; meanwhile its bursts show the old positions. The
    contract says the echo means "done"; the PC must not be fooled and the conformance test must
    flag it."""

    def __init__(self, *args: Any, move_time: float = 0.15, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.move_time = move_time
        self._late: tuple[Any, float] | None = None

    def _on_reset(self, frame: Any) -> None:
        if self.state in (ControllerState.READY, ControllerState.ACTIVE):
            self._echo = int(frame.signals["Counter"])  # "done" before moving
            self._echo_time = self.time
            self._set_state(ControllerState.READY)
            self._late = (frame, time.monotonic() + self.move_time)
            self._send_burst()
            return
        super()._on_reset(frame)

    def _service(self, now: float) -> None:
        if self._late is not None and now >= self._late[1]:
            frame, self._late = self._late[0], None
            self._echo = COUNTER_NONE  # not a repeat: the move happens now
            super()._on_reset(frame)
        super()._service(now)


class BlockedGripper(ToyGripper):
    """A toy gripper whose ``grasp`` reset stops short: finger 2's swing actor ends ``short``
    rad before its target (a ball or an obstacle in the way)."""

    def __init__(self, short: float = 0.36, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.short = short
        self._blocked = False

    def reset(
        self, posture: str = "rest", *, ball_quat: ArrayLike | None = None, seed: int | None = None
    ) -> GripperState:
        super().reset(posture, ball_quat=ball_quat, seed=seed)
        self._blocked = posture == "grasp"
        if self._blocked:
            self._pos[4] -= self.short
        return self.read()

    def advance(self) -> GripperState:
        super().advance()
        if self._blocked:
            self._pos[4] = min(self._pos[4], self._targets[4] - self.short)
        return self.read()


# --- fault-injection soak ------------------------------------------------------------------------
#: The rows of :data:`~dexgrip.backends.can.safety.FAULT_TABLE` that :func:`soak` injects; each
#: must end in its row's ``error`` (a HardwareError matching it), or recover where that is None.
SOAK_KEYS: tuple[str, ...] = (
    "feedback_drop",
    "command_drop",
    "duplicate",
    "rate",
    "command_lost_always",
    "feedback_lost_always",
    "silent",
    "pressure_low",
    "ir_sensor",
    "internal",
    "encoder",
    "operator_stop",
    "pc_stop",
    "reboot",
    "partial_set",
    "imu_stale",
    "interrupt",
)


class _SoakBus(VirtualBus):
    """The backend's bus in the soak: its ``fail_at``-th FingerCommand frame fails to send."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.fail_at: int | None = None

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.fail_at is not None and msg.arbitration_id in FINGER_COMMAND_IDS:
            self.fail_at -= 1
            if self.fail_at <= 0:
                self.fail_at = None
                raise can.CanOperationError("transmit buffer full (soak)")
        super().send(msg, timeout)


class _WireCheck(can.Listener):
    """A third node on the bus: counts command targets outside the limits."""

    def __init__(self, low: NDArray[np.float64], high: NDArray[np.float64]) -> None:
        self.codec = Codec()
        self.low, self.high = low, high
        self.frames = 0
        self.outside: list[str] = []

    def on_message_received(self, msg: can.Message) -> None:
        if msg.arbitration_id not in FINGER_COMMAND_IDS or len(msg.data) != 8:
            return
        f = FINGER_COMMAND_IDS.index(FrameId(msg.arbitration_id))
        s = self.codec.decode(msg).signals
        t = np.array([s["Target1"], s["Target2"], s["Target3"]])
        lo, hi = self.low[3 * f : 3 * f + 3] - 1e-4, self.high[3 * f : 3 * f + 3] + 1e-4
        self.frames += 1
        if np.any(t < lo) or np.any(t > hi):
            self.outside.append(f"finger {f + 1}: {t}")


def soak(cycles: int, seed: int = 0, fault_rate: float = 0.1) -> dict[str, Any]:
    """Run ``cycles`` control cycles against a lock-step toy controller, injecting a random fault
    of :data:`SOAK_KEYS` before a cycle with probability ``fault_rate``; check that each
    ends in its outcome, recover (release / reset) and go on.

    Returns counts per fault, the longest time to detect per fault (s, wall), the frames on the
    wire outside the limits (must be none), threads left behind, and ``mismatches``: faults whose
    outcome was not the documented one (must be empty). Raises nothing for a wrong outcome.
    """
    rng = np.random.default_rng(seed)
    keys = sorted(SOAK_KEYS)
    expected = {c.key: c.error for c in FAULT_TABLE}
    before = set(threading.enumerate())
    channel = unique_channel("dexgrip-soak")
    tx, rx = Switch(), Switch()
    counts: dict[str, int] = {k: 0 for k in keys}
    detect: dict[str, float] = {}
    mismatches: list[str] = []
    armed = threading.Event()
    main_thread = threading.current_thread()

    def clock() -> float:
        if armed.is_set() and threading.current_thread() is main_thread:
            armed.clear()
            raise KeyboardInterrupt
        return time.monotonic()

    ctl = SimulatedController(
        ToyGripper(),
        interface="virtual",
        channel=channel,
        tx_filter=tx,
        rx_filter=rx,
        command_timeout=2.0,
        heartbeat_timeout=2.0,
    )
    done = 0
    with ctl:
        bus = _SoakBus(channel=channel)
        spy_bus = can.Bus(interface="virtual", channel=channel)
        be = CanBackend(
            bus=bus,
            clock=clock,
            feedback_timeout=0.15,
            echo_timeout=0.15,
            cycle_timeout=1.0,
            imu_timeout=0.15,
            min_command_interval=0.0,
        )
        wire = _WireCheck(be.actor_low, be.actor_high)
        notifier = can.Notifier(spy_bus, [wire])
        try:
            state = be.reset("grasp")
            base = state.actor_targets.copy()
            while done < cycles:
                key = keys[int(rng.integers(len(keys)))] if rng.random() < fault_rate else None
                if key is None:
                    be.command(base + 0.05 * rng.uniform(-1, 1, N_ACTORS))
                    be.advance()
                    done += 1
                    continue
                counts[key] += 1
                start = time.monotonic()
                error: HardwareError | KeyboardInterrupt | None = None
                try:
                    _inject(key, ctl, be, bus, tx, rx, rng, base, armed)
                    for _ in range(20):
                        be.command(base + 0.05 * rng.uniform(-1, 1, N_ACTORS))
                        be.advance()
                        done += 1
                        if expected[key] is None:
                            break
                except (HardwareError, KeyboardInterrupt) as exc:
                    error = exc
                took = time.monotonic() - start
                want = expected[key]
                got = None if error is None else f"{type(error).__name__}: {error}"
                if (want is None) != (got is None) or (
                    want is not None and not re.search(want, got or "")
                ):
                    mismatches.append(f"{key}: expected {want!r}, got {got!r}")
                elif error is not None:
                    detect[key] = max(detect.get(key, 0.0), took)
                    if be.safety.state not in (Safety.HOLD, Safety.ESTOP):
                        mismatches.append(f"{key}: backend {be.safety.state.name}, not holding")
                _recover(key, ctl, be, tx, rx)
                state = be.reset("grasp")
                base = state.actor_targets.copy()
        finally:
            be.close()
            notifier.stop()
            spy_bus.shutdown()
            bus.shutdown()
    left = [t.name for t in threading.enumerate() if t not in before and t.is_alive()]
    return {
        "cycles": done,
        "counts": counts,
        "detect_s": detect,
        "mismatches": mismatches,
        "outside_limits": wire.outside,
        "command_frames": wire.frames,
        "threads_left": left,
    }


def _inject(
    key: str,
    ctl: SimulatedController,
    be: CanBackend,
    bus: _SoakBus,
    tx: Switch,
    rx: Switch,
    rng: np.random.Generator,
    base: NDArray[np.float64],
    armed: threading.Event,
) -> None:
    with tx._lock, rx._lock:
        if key == "feedback_drop":
            tx.drop, tx.drop_count = {int(FINGER_FEEDBACK_IDS[int(rng.integers(4))])}, 1
        elif key == "command_drop":
            rx.drop, rx.drop_count = {int(FINGER_COMMAND_IDS[int(rng.integers(4))])}, 1
        elif key == "duplicate":
            tx.duplicate = {int(FrameId.CONTROLLER_STATUS), *map(int, FINGER_FEEDBACK_IDS)}
        elif key == "command_lost_always":
            rx.drop, rx.drop_count = {int(FrameId.FINGER_COMMAND_3)}, None
        elif key == "feedback_lost_always":
            tx.drop, tx.drop_count = {int(FrameId.FINGER_FEEDBACK_2)}, None
        elif key == "silent":
            tx.silent = True
        elif key == "imu_stale":
            tx.drop, tx.drop_count = {int(f) for f in IMU_IDS}, None
    if key == "imu_stale":  # the link is down for longer than imu_timeout (wall time)
        time.sleep(be.config.imu_timeout + 0.05)
    if key == "rate":
        be.command(base + rng.choice([-1.0, 1.0]) * 50.0)  # clipped and rate limited
    elif key in ("pressure_low", "ir_sensor", "internal"):
        ctl.inject_fault(Fault[key.upper()])
        ctl.wait_until(lambda c: c.state == ControllerState.FAULT)
    elif key == "encoder":
        ctl.set_encoder_fault(4)
        ctl.wait_until(lambda c: c.state == ControllerState.FAULT)
    elif key == "operator_stop":
        ctl.trigger_emergency_stop()
        ctl.wait_until(lambda c: c.state == ControllerState.ESTOP)
    elif key == "pc_stop":
        with rx._lock:
            rx.drop, rx.drop_count = {int(FrameId.EMERGENCY_STOP)}, 1
        be.emergency_stop()  # confirmed despite the lost first frame, or raises
        if ctl.state != ControllerState.ESTOP:
            raise HardwareError("soak: the PC stop returned but the controller is not in ESTOP")
        be.reset_emergency_stop()
        be.reset("grasp")
    elif key == "reboot":
        boot = ctl.boot_id
        ctl.reboot()
        ctl.wait_until(lambda c: c.boot_id != boot and c.state == ControllerState.READY)
    elif key == "partial_set":
        bus.fail_at = int(rng.integers(1, 5))
    elif key == "interrupt":
        armed.set()


def _recover(key: str, ctl: SimulatedController, be: CanBackend, tx: Switch, rx: Switch) -> None:
    with tx._lock, rx._lock:
        tx.drop, tx.drop_count, tx.duplicate, tx.silent = set(), None, set(), False
        rx.drop, rx.drop_count = set(), None
    if key in ("pressure_low", "ir_sensor"):
        ctl.inject_fault(Fault[key.upper()], present=False)
    elif key == "internal":
        ctl.reboot()  # only a restart clears INTERNAL
        ctl.wait_until(lambda c: c.state == ControllerState.READY and not c.faults)
    elif key == "encoder":
        ctl.set_encoder_fault(4, present=False)
    elif key == "operator_stop":
        ctl.reset_local_stop()
        ctl.wait_until(lambda c: c.state != ControllerState.ESTOP)
        be.reset_emergency_stop()
