"""The IMU link: where the ball's orientation comes from.

On the real gripper the IMU inside the ball talks Bluetooth (RFCOMM, a serial port to the PC);
:class:`SerialImu` reads it with pyserial (``pip install "dexgrip[serial]"``). In simulation the
:class:`~dexgrip.backends.can.simulated_controller.SimulatedController` sends the simulated IMU
as frames on the same CAN bus, and :class:`CanBusImu` (fed by the backend's receive thread)
turns them into samples. :class:`FakeImu` is for tests.

Orientation is kept as the IMU gives it: a unit quaternion (w, x, y, z) and Euler angles
(roll, pitch, yaw) in radians in the convention of eq. (2) (see :mod:`dexgrip.rotations`).
"""

from __future__ import annotations

import abc
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dexgrip.backends.base import HardwareError
from dexgrip.rotations import euler_to_quat, quat_to_euler

MS_PER_S = 1000.0
SERIAL_HINT = 'SerialImu needs pyserial: pip install "dexgrip[serial]"'


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading.

    Attributes:
        quat: (4,) unit quaternion (w, x, y, z), IMU frame relative to the world.
        euler: (3,) (roll, pitch, yaw) radians, eq. (2) convention.
        gyro: (3,) rad/s, IMU frame.
        accel: (3,) m/s^2, IMU frame.
        time: ``time.monotonic()`` when the PC received the sample, seconds.
        seq: sample counter of the IMU (wraps as the device's does).
        device_time: the IMU's own timestamp, seconds, if it sends one.
    """

    quat: NDArray[np.float64]
    euler: NDArray[np.float64]
    gyro: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    accel: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    time: float = 0.0
    seq: int = 0
    device_time: float | None = None


def make_sample(
    *,
    quat: ArrayLike | None = None,
    euler: ArrayLike | None = None,
    gyro: ArrayLike | None = None,
    accel: ArrayLike | None = None,
    time_s: float,
    seq: int = 0,
    device_time: float | None = None,
) -> ImuSample:
    """An :class:`ImuSample` from a quaternion and/or Euler angles (the missing one is derived)."""
    if quat is not None:
        q = np.asarray(quat, dtype=np.float64)
    elif euler is not None:
        q = euler_to_quat(euler)
    else:
        raise ValueError("an IMU sample needs a quaternion or Euler angles")
    q = q / np.linalg.norm(q)
    e = quat_to_euler(q) if euler is None else np.asarray(euler, dtype=np.float64)
    return ImuSample(
        quat=q,
        euler=e,
        gyro=np.zeros(3) if gyro is None else np.asarray(gyro, dtype=np.float64),
        accel=np.zeros(3) if accel is None else np.asarray(accel, dtype=np.float64),
        time=float(time_s),
        seq=int(seq),
        device_time=device_time,
    )


class ImuSource(abc.ABC):  # noqa: B024 - start/close are optional hooks
    """Something that delivers :class:`ImuSample` s. Thread-safe; use as a context manager."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._latest: ImuSample | None = None
        self._count = 0

    def start(self) -> None:  # noqa: B027 - optional hook
        """Begin receiving (open the port, start a thread). Idempotent."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Stop receiving and release the port; joins any thread. Idempotent."""

    def latest(self) -> ImuSample | None:
        """The newest sample, or None before the first."""
        with self._cond:
            return self._latest

    @property
    def sample_count(self) -> int:
        """Samples received so far."""
        with self._cond:
            return self._count

    def wait_for_sample(self, after: int = 0, timeout: float = 1.0) -> ImuSample | None:
        """Wait until more than ``after`` samples arrived (``timeout`` s); newest or None."""
        with self._cond:
            self._cond.wait_for(lambda: self._count > after, timeout=timeout)
            return self._latest if self._count > after else None

    def _publish(self, sample: ImuSample) -> None:
        with self._cond:
            self._latest = sample
            self._count += 1
            self._cond.notify_all()

    def __enter__(self) -> ImuSource:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class FakeImu(ImuSource):
    """An IMU you feed by hand (tests), or from a backend's state with :meth:`feed`."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__()
        self._clock = clock

    def push(
        self,
        *,
        quat: ArrayLike | None = None,
        euler: ArrayLike | None = None,
        gyro: ArrayLike | None = None,
        accel: ArrayLike | None = None,
        time_s: float | None = None,
        device_time: float | None = None,
    ) -> ImuSample:
        """Publish a sample (``time_s`` defaults to the clock now)."""
        sample = make_sample(
            quat=quat,
            euler=euler,
            gyro=gyro,
            accel=accel,
            time_s=self._clock() if time_s is None else time_s,
            seq=self.sample_count,
            device_time=device_time,
        )
        self._publish(sample)
        return sample

    def feed(self, state: Any) -> ImuSample:
        """Publish the orientation of a :class:`~dexgrip.backends.base.GripperState`."""
        return self.push(
            quat=state.ball_quat,
            euler=state.ball_euler,
            gyro=state.gyro,
            accel=state.accel,
            device_time=state.imu_time,
        )


class NoImu(ImuSource):
    """No IMU: never yields a sample (``hw check --no-imu``; the contract's CAN bus carries none).

    Use with ``CanBackend(imu=NoImu(), require_imu=False)``: the orientation then reads NaN.
    """


class CanBusImu(ImuSource):
    """The simulated ball's IMU, assembled from ImuQuat/Euler/Gyro/Accel frames on the CAN bus.

    The owner (the CAN backend's receive listener) calls :meth:`on_frame` with decoded signals;
    a sample is published when the Euler frame (which carries the sample counter) completes the
    quaternion sent before it. Gyro and accel are taken from their frames of the same sample.
    """

    def __init__(self) -> None:
        super().__init__()
        self._quat: NDArray[np.float64] | None = None
        self._gyro = np.zeros(3)
        self._accel = np.zeros(3)

    def on_quat(self, signals: dict[str, float]) -> None:
        """ImuQuat frame received."""
        self._quat = np.array(
            [signals["QuatW"], signals["QuatX"], signals["QuatY"], signals["QuatZ"]]
        )

    def on_euler(self, signals: dict[str, float], time_s: float) -> None:
        """ImuEuler frame received: publishes a sample if a quaternion came first."""
        if self._quat is None or not np.linalg.norm(self._quat) > 0.5:
            return
        euler = np.array([signals["Roll"], signals["Pitch"], signals["Yaw"]])
        self._publish(
            make_sample(
                quat=self._quat,
                euler=euler,
                gyro=self._gyro.copy(),
                accel=self._accel.copy(),
                time_s=time_s,
                seq=int(signals["Sample"]),
            )
        )

    def on_gyro(self, signals: dict[str, float]) -> None:
        """ImuGyro frame received."""
        self._gyro = np.array([signals["GyroX"], signals["GyroY"], signals["GyroZ"]])

    def on_accel(self, signals: dict[str, float]) -> None:
        """ImuAccel frame received."""
        self._accel = np.array([signals["AccelX"], signals["AccelY"], signals["AccelZ"]])


def parse_imu_line(line: str | bytes, time_s: float, degrees: bool = True) -> ImuSample:
    """Parse one line of the IMU's ASCII stream.

    Format (one sample per line, comma separated, optional ``*XX`` checksum ignored)::

        $IMU,<t_ms>,<qw>,<qx>,<qy>,<qz>,<roll>,<pitch>,<yaw>[,<gx>,<gy>,<gz>,<ax>,<ay>,<az>]

    Euler angles in degrees when ``degrees`` (what most Bluetooth IMUs print), else radians;
    gyro in the same angle unit per second, accel in m/s^2. Either the quaternion or the Euler
    fields may be empty, the other is then derived. Raises ``ValueError`` for anything else.
    """
    text = line.decode("ascii", errors="replace") if isinstance(line, bytes) else line
    text = text.strip().split("*", 1)[0]
    parts = text.split(",")
    if not parts or parts[0] != "$IMU" or len(parts) not in (9, 15):
        raise ValueError(f"not an IMU line: {text[:60]!r}")

    def floats(items: list[str]) -> NDArray[np.float64] | None:
        if all(not s.strip() for s in items):
            return None
        return np.array([float(s) for s in items])

    device_ms = float(parts[1]) if parts[1].strip() else None
    quat = floats(parts[2:6])
    euler = floats(parts[6:9])
    unit = np.pi / 180.0 if degrees else 1.0
    if euler is not None:
        euler = euler * unit
    gyro = accel = None
    if len(parts) == 15:
        g = floats(parts[9:12])
        gyro = None if g is None else g * unit
        accel = floats(parts[12:15])
    for name, arr in (("quaternion", quat), ("euler", euler)):
        if arr is not None and not np.all(np.isfinite(arr)):
            raise ValueError(f"IMU line has a non-finite {name}: {text[:60]!r}")
    return make_sample(
        quat=quat,
        euler=euler,
        gyro=gyro,
        accel=accel,
        time_s=time_s,
        device_time=None if device_ms is None else device_ms / MS_PER_S,
    )


class SerialImu(ImuSource):
    """The ball's Bluetooth IMU over a serial port (RFCOMM, e.g. ``/dev/rfcomm0``), via pyserial.

    A reader thread parses lines with ``parser`` (default :func:`parse_imu_line`); lines that do
    not parse are counted in :attr:`bad_lines` and skipped. ``port`` is anything
    ``serial.serial_for_url`` accepts (``/dev/rfcomm0``, ``COM5``, ``loop://`` for tests), or an
    already open file-like object with ``readline()``.
    """

    def __init__(
        self,
        port: str | Any,
        baudrate: int = 115200,
        *,
        degrees: bool = True,
        read_timeout: float = 0.05,
        parser: Callable[[bytes, float], ImuSample] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__()
        self.port = port
        self.baudrate = baudrate
        self.read_timeout = read_timeout
        self._degrees = degrees
        self._parser = parser
        self._clock = clock
        self._stream: Any = None
        self._owns_stream = False
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.bad_lines = 0
        self.error: BaseException | None = None

    def start(self) -> None:
        """Open the port and start the reader thread."""
        if self._thread is not None:
            return
        if isinstance(self.port, str):
            try:  # pyserial is optional (the serial extra)
                import serial
            except ImportError as exc:
                raise ImportError(SERIAL_HINT) from exc
            try:
                self._stream = serial.serial_for_url(
                    self.port, baudrate=self.baudrate, timeout=self.read_timeout
                )
            except (serial.SerialException, OSError, ValueError) as exc:
                raise HardwareError(
                    f"cannot open the IMU serial port {self.port!r} ({exc}); check the path and "
                    "the Bluetooth pairing (rfcomm bind), or run without an IMU (--no-imu)"
                ) from None
            self._owns_stream = True
        else:
            self._stream = self.port
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="dexgrip-serial-imu", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                line = self._stream.readline()
            except Exception as exc:  # port closed or device gone: report, stop reading
                if not self._stop.is_set():
                    self.error = exc
                return
            if not line:
                continue
            try:
                now = self._clock()
                if self._parser is not None:
                    sample = self._parser(line, now)
                else:
                    sample = parse_imu_line(line, now, degrees=self._degrees)
            except ValueError:
                self.bad_lines += 1
                continue
            self._publish(sample)

    def close(self) -> None:
        """Stop the reader thread, then close the port (if this object opened it)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=max(1.0, 5 * self.read_timeout))
            self._thread = None
        if self._owns_stream and self._stream is not None:
            self._stream.close()
        self._stream = None
