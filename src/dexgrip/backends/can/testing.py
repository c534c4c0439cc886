"""Test helpers for the CAN path without MuJoCo: a tiny kinematic gripper and frame filters."""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any

import can
import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexgrip.backends.base import Backend, GripperState
from dexgrip.backends.can.backend import DEFAULT_ACTOR_HIGH, DEFAULT_ACTOR_LOW, CanBackend
from dexgrip.backends.can.postures import model_postures
from dexgrip.backends.can.protocol import COUNTER_NONE, ControllerState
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
