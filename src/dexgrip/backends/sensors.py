"""What the simulated gripper's sensors report: profiles and the stateful sensor model.

A :class:`SensorProfile` says how far each reading strays from the simulator's truth. The
:class:`SensorModel` of a :class:`~dexgrip.backends.MujocoBackend` applies it:

- **IMU** (a 9-axis fusion chip in the ball, sent over Bluetooth): samples at ``imu_rate``,
  each sample lost with probability ``imu_dropout`` (the last one received is kept), delivered
  ``imu_latency`` seconds late; Gaussian orientation noise ``imu_noise``; a yaw error that
  drifts: its rate starts at ``N(0, yaw_drift)`` each episode and walks by
  ``yaw_drift_walk * sqrt(dt)``.
- **IR height**: a bias drawn once per episode (``N(0, ir_bias)``), then noise ``ir_noise``;
  a reading at the sensor's cut-off (nothing seen) stays exact.
- **Encoders**: noise ``encoder_noise``, then quantised to ``encoder_resolution``.

The ``ideal`` profile reports the truth at the end of each control period, as an exact
``framequat`` and ray cast do. ``realistic`` is documented, with its sources, in
``docs/model.md``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, fields, replace
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from dexgrip.rotations import quat_multiply


@dataclass(frozen=True)
class SensorProfile:
    """How the simulated sensors differ from the truth (all zero = ``ideal``).

    Attributes:
        encoder_noise: actor position noise, rad (standard deviation).
        encoder_resolution: encoder quantisation step, rad (0: none).
        ir_noise: infrared height noise per reading, m (standard deviation).
        ir_bias: spread of the per-episode infrared offset, m (standard deviation).
        imu_rate: IMU samples per second that reach the PC (0: one exact sample per read).
        imu_latency: age of the newest IMU sample at the PC, s.
        imu_dropout: probability that one IMU sample is lost on the radio link.
        imu_noise: orientation noise, rad (standard deviation of a random small rotation).
        yaw_drift: spread of the fusion's yaw drift rate at the start of an episode, rad/s.
        yaw_drift_walk: random walk of that drift rate, rad/s per sqrt(s).
        gyro_noise: angular velocity noise, rad/s (standard deviation).
        accel_noise: accelerometer noise, m/s^2 (standard deviation).
    """

    encoder_noise: float = 0.0
    encoder_resolution: float = 0.0
    ir_noise: float = 0.0
    ir_bias: float = 0.0
    imu_rate: float = 0.0
    imu_latency: float = 0.0
    imu_dropout: float = 0.0
    imu_noise: float = 0.0
    yaw_drift: float = 0.0
    yaw_drift_walk: float = 0.0
    gyro_noise: float = 0.0
    accel_noise: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (number and math.isfinite(value) and value >= 0):
                raise ValueError(f"SensorProfile.{f.name}={value!r} must be a finite number >= 0")
        if self.imu_dropout >= 1.0:
            raise ValueError(f"SensorProfile.imu_dropout={self.imu_dropout} must be < 1")
        if self.imu_latency > 0 and self.imu_rate == 0:
            raise ValueError("SensorProfile.imu_latency needs imu_rate > 0 (samples to delay)")

    @cached_property
    def ideal(self) -> bool:
        """True when every reading is the simulator's truth."""
        return all(getattr(self, f.name) == 0 for f in fields(self))

    def scaled(self, factor: float) -> SensorProfile:
        """The same profile with every error magnitude times ``factor`` (rates unchanged)."""
        keep = {"imu_rate", "imu_latency", "imu_dropout"}
        return replace(
            self,
            **{f.name: getattr(self, f.name) * factor for f in fields(self) if f.name not in keep},
        )

    def to_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SensorProfile:
        unknown = set(data) - {f.name for f in fields(cls)}
        if unknown:
            names = sorted(f.name for f in fields(cls))
            raise ValueError(f"unknown sensor profile keys {sorted(unknown)}; known: {names}")
        return cls(**data)


#: The named profiles (``docs/model.md`` gives each value's source).
SENSOR_PROFILES: dict[str, SensorProfile] = {
    "ideal": SensorProfile(),
    "realistic": SensorProfile(
        encoder_noise=math.radians(0.1),
        encoder_resolution=2 * math.pi / 4096,
        ir_noise=0.001,
        ir_bias=0.001,
        imu_rate=50.0,
        imu_latency=0.04,
        imu_dropout=0.02,
        imu_noise=math.radians(0.5),
        yaw_drift=math.radians(0.1),
        yaw_drift_walk=math.radians(0.01),
        gyro_noise=0.01,
        accel_noise=0.05,
    ),
}


def sensor_profile(profile: str | SensorProfile | dict[str, Any] | None) -> SensorProfile:
    """A profile from its name, a dict of fields, or itself (None: ``ideal``)."""
    if profile is None:
        return SENSOR_PROFILES["ideal"]
    if isinstance(profile, SensorProfile):
        return profile
    if isinstance(profile, dict):
        return SensorProfile.from_dict(profile)
    if profile not in SENSOR_PROFILES:
        raise ValueError(
            f"unknown sensor profile {profile!r}; choose one of {tuple(SENSOR_PROFILES)}"
        )
    return SENSOR_PROFILES[profile]


@dataclass(frozen=True)
class ImuSample:
    """One IMU sample as the chip measured it (truth plus the chip's own errors)."""

    time: float  # s, simulated clock
    quat: NDArray[np.float64]  # (w, x, y, z)
    gyro: NDArray[np.float64]  # rad/s
    accel: NDArray[np.float64]  # m/s^2


class _Measured(NamedTuple):
    """One IMU sample with its errors drawn but its orientation errors not yet applied: only
    the sample that reaches the PC at a read is finished (:meth:`finished`)."""

    time: float  # s, simulated clock
    quat: NDArray[np.float64]  # true (w, x, y, z)
    yaw: float  # heading error, rad
    noise: NDArray[np.float64] | None  # orientation noise, a rotation vector, rad
    gyro: NDArray[np.float64]  # rad/s, with its noise
    accel: NDArray[np.float64]  # m/s^2, with its noise

    def finished(self) -> ImuSample:
        """The sample as the chip reports it: the heading error, then the noise, applied."""
        q = self.quat
        if self.yaw:
            q = quat_multiply(_z_turn(self.yaw), q)  # a heading error about the world's z
        if self.noise is not None:
            q = quat_multiply(_small_rotation(self.noise), q)
        return ImuSample(self.time, q / np.linalg.norm(q), self.gyro, self.accel)


class SensorModel:
    """Turns true readings into what a profile's sensors report; one per backend.

    Call :meth:`begin` at every reset, :meth:`record_imu` at every IMU sample time during a
    control period, and the ``*_reading`` methods when the backend is read.
    """

    def __init__(self, profile: SensorProfile, rng: np.random.Generator) -> None:
        self.profile = profile
        self.rng = rng
        self._samples: deque[_Measured] = deque()
        self._delivered: ImuSample | None = None
        self._ir_offset = 0.0
        self._yaw = 0.0
        self._yaw_rate = 0.0
        self._last_time = 0.0

    @property
    def sample_interval(self) -> float:
        """Seconds between IMU samples (0 when the profile samples at every read)."""
        return 0.0 if self.profile.imu_rate == 0 else 1.0 / self.profile.imu_rate

    def begin(self, rng: np.random.Generator, time: float, quat, gyro, accel) -> None:
        """Start an episode at ``time``: new offsets, an empty radio buffer, one sample."""
        p = self.profile
        self.rng = rng
        self._samples.clear()
        self._delivered = None
        self._ir_offset = float(rng.normal(0.0, p.ir_bias)) if p.ir_bias else 0.0
        self._yaw = 0.0
        self._yaw_rate = float(rng.normal(0.0, p.yaw_drift)) if p.yaw_drift else 0.0
        self._last_time = time
        self.record_imu(time, quat, gyro, accel)
        self._delivered = self._samples[-1].finished()

    def record_imu(self, time: float, quat, gyro, accel) -> None:
        """The IMU takes a sample of the true motion at ``time`` (s)."""
        p, rng = self.profile, self.rng
        dt = max(time - self._last_time, 0.0)
        self._last_time = time
        if p.yaw_drift_walk and dt:
            self._yaw_rate += float(rng.normal(0.0, p.yaw_drift_walk * math.sqrt(dt)))
        self._yaw += self._yaw_rate * dt
        noise = rng.normal(0.0, p.imu_noise, 3) if p.imu_noise else None
        g = np.array(gyro, dtype=np.float64)
        a = np.array(accel, dtype=np.float64)
        if p.gyro_noise:
            g = g + rng.normal(0.0, p.gyro_noise, 3)
        if p.accel_noise:
            a = a + rng.normal(0.0, p.accel_noise, 3)
        lost = p.imu_dropout > 0 and rng.random() < p.imu_dropout
        if not lost or self._delivered is None:
            q = np.array(quat, dtype=np.float64)
            self._samples.append(_Measured(time, q, self._yaw, noise, g, a))

    def imu_reading(self, now: float) -> ImuSample:
        """The newest sample that has reached the PC by ``now`` (s)."""
        due = now - self.profile.imu_latency + 1e-9
        newest = None
        while self._samples and self._samples[0].time <= due:
            newest = self._samples.popleft()
        if newest is not None:
            self._delivered = newest.finished()
        assert self._delivered is not None, "begin() first"
        return self._delivered

    def height_reading(self, height: float, cutoff: float) -> float:
        """The IR height (m) reported for a true ``height``."""
        if height >= cutoff:
            return cutoff
        p = self.profile
        reading = height + self._ir_offset
        if p.ir_noise:
            reading += float(self.rng.normal(0.0, p.ir_noise))
        return min(reading, cutoff)

    def encoder_reading(self, positions: NDArray[np.float64]) -> NDArray[np.float64]:
        """Encoder readings (rad) of the true actor positions."""
        p = self.profile
        out = positions
        if p.encoder_noise:
            out = out + self.rng.normal(0.0, p.encoder_noise, out.shape)
        if p.encoder_resolution:
            out = np.round(out / p.encoder_resolution) * p.encoder_resolution
        return out

    @property
    def yaw_error(self) -> float:
        """The IMU's heading error now, rad (for diagnostics)."""
        return self._yaw


def _z_turn(angle: float) -> NDArray[np.float64]:
    return np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])


def _small_rotation(rotation_vector: NDArray[np.float64]) -> NDArray[np.float64]:
    angle = float(np.linalg.norm(rotation_vector))
    if angle == 0:
        return np.array([1.0, 0.0, 0.0, 0.0])
    axis = rotation_vector / angle
    return np.concatenate(([math.cos(angle / 2)], math.sin(angle / 2) * axis))
