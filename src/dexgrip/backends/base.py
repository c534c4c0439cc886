"""The one interface that the simulation and the real gripper both implement.

Envs talk only to a :class:`Backend`: reset to a named posture, command all 12 actor targets in
one call, advance one control period, read a :class:`GripperState`. Everything an env observes or
rewards comes from the ``GripperState``, which holds only what the real gripper measures
(encoders, the infrared height sensor, the ball's IMU). Rendering and ground truth are optional
capabilities of a backend, never inputs to observations or rewards.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from types import TracebackType

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexgrip.constants import ACTOR_NAMES, N_ACTORS, POSTURES


class HardwareError(RuntimeError):
    """A backend could not keep its contract (stale feedback, fault, emergency stop, ...)."""


@dataclass(frozen=True)
class GripperState:
    """What the gripper measures at one instant.

    Attributes:
        actor_positions: (12,) measured actor positions in :data:`ACTOR_NAMES` order, radians.
        actor_targets: (12,) targets in force (after clipping), radians.
        ball_height: distance from the infrared sensor in the socket up to the ball's underside,
            metres; the sensor's maximum range when nothing is in front of it.
        ball_quat: (4,) ball orientation as the IMU reports it, unit quaternion (w, x, y, z),
            IMU frame relative to the world (z up).
        ball_euler: (3,) the same orientation as (roll, pitch, yaw) radians, the convention of the
            paper's eq. (2) (see :mod:`dexgrip.rotations`).
        gyro: (3,) IMU angular velocity, rad/s, in the IMU frame.
        accel: (3,) IMU specific force, m/s^2, in the IMU frame.
        time: backend clock at the reading, seconds (simulated time, or monotonic time on hardware).
        imu_time: time of the IMU sample the orientation came from, seconds, same clock.
        step: number of control periods advanced since the last reset.
        faults: controller fault bits (``dexgrip.backends.can.protocol.Fault``); 0 where the
            backend has no controller (simulation).
        finger_status: per-finger status bits, fingers 1-4
            (``dexgrip.backends.can.protocol.FingerStatus``); zeros in simulation.
    """

    actor_positions: NDArray[np.float64]
    actor_targets: NDArray[np.float64]
    ball_height: float
    ball_quat: NDArray[np.float64]
    ball_euler: NDArray[np.float64]
    gyro: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    accel: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    time: float = 0.0
    imu_time: float = 0.0
    step: int = 0
    faults: int = 0
    finger_status: tuple[int, ...] = (0, 0, 0, 0)


@dataclass(frozen=True)
class GroundTruth:
    """Simulator-only truth about the ball, for tests and diagnostics (never for observations)."""

    ball_position: NDArray[np.float64]  # (3,) metres, world frame
    ball_quat: NDArray[np.float64]  # (4,) (w, x, y, z)
    touching_floor: bool  # the ball touches the socket floor or seat
    tip_contacts: int  # number of finger tips touching the ball
    finger_contacts: int = 0  # contacts of the ball with any finger geom, tips included


class Backend(abc.ABC):
    """A gripper, simulated or real. Use as a context manager or call :meth:`close`.

    Subclasses set :attr:`actor_low`, :attr:`actor_high` (radians, (12,)) and
    :attr:`control_period` (seconds) and implement the abstract methods.
    """

    actor_names: tuple[str, ...] = ACTOR_NAMES
    postures: tuple[str, ...] = POSTURES
    actor_low: NDArray[np.float64]
    actor_high: NDArray[np.float64]
    control_period: float

    @abc.abstractmethod
    def reset(
        self,
        posture: str = "rest",
        *,
        ball_quat: ArrayLike | None = None,
        seed: int | None = None,
    ) -> GripperState:
        """Move to a named posture and return the first reading.

        ``ball_quat`` asks for an initial ball orientation (the simulator sets it; hardware can
        only ask the operator). ``seed`` reseeds the backend's sensor noise.
        """

    @abc.abstractmethod
    def command(self, targets: ArrayLike) -> NDArray[np.float64]:
        """Set all 12 actor targets (radians) at once; returns the command actually sent.

        Targets outside the actor limits are clipped to them. A vector of the wrong length or
        with NaN raises ``ValueError`` and changes nothing.
        """

    @abc.abstractmethod
    def advance(self) -> GripperState:
        """Let one control period pass under the current command and return the new reading."""

    @abc.abstractmethod
    def read(self) -> GripperState:
        """The latest reading, without advancing time."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release resources. Idempotent."""

    # --- optional capabilities ------------------------------------------------------------
    supports_rendering: bool = False
    supports_ground_truth: bool = False

    def render(self, width: int = 640, height: int = 480, camera: str | None = None) -> np.ndarray:
        """An RGB frame (height, width, 3) uint8, where the backend can render."""
        raise NotImplementedError(f"{type(self).__name__} cannot render")

    def posture_targets(self, posture: str) -> NDArray[np.float64] | None:
        """The actor targets (radians) a posture commands, without moving; None if unknown."""
        self.check_posture(posture)
        return None

    def ground_truth(self) -> GroundTruth:
        """True ball pose and contacts, where the backend knows them (simulation)."""
        raise NotImplementedError(f"{type(self).__name__} has no ground truth")

    # --- helpers --------------------------------------------------------------------------
    def validate_targets(self, targets: ArrayLike) -> NDArray[np.float64]:
        """Check shape and finiteness, then clip to the actor limits (radians)."""
        arr = np.asarray(targets, dtype=np.float64)
        if arr.shape != (N_ACTORS,):
            raise ValueError(
                f"targets must have shape ({N_ACTORS},) in ACTOR_NAMES order, got {arr.shape}"
            )
        if not all(np.isfinite(arr).tolist()):  # tolist: quicker than .all() on 12 values
            names = [self.actor_names[i] for i in np.flatnonzero(~np.isfinite(arr))]
            raise ValueError(f"targets contain NaN or inf for {names}; send finite radians")
        return np.minimum(np.maximum(arr, self.actor_low), self.actor_high)

    def check_posture(self, posture: str) -> None:
        """Raise ``ValueError`` for a posture this backend does not know."""
        if posture not in self.postures:
            raise ValueError(f"unknown posture {posture!r}; choose one of {self.postures}")

    def __enter__(self) -> Backend:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
