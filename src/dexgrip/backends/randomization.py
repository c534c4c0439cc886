"""Domain randomisation: ranges of the physics a real gripper may have, and one draw of them.

An env draws a :class:`PhysicsSample` from :class:`PhysicsRanges` at every reset, from its own
``np_random``, and hands it to a backend that ``supports_randomization``
(:meth:`dexgrip.backends.MujocoBackend.randomize`). Scale factors multiply the nominal model's
value; the other fields are absolute. ``docs/robustness.md`` names the reason for every default
range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dexgrip.backends.sensors import SENSOR_PROFILES
from dexgrip.constants import N_ACTORS

Interval = tuple[float, float]
_MAY_BE_ZERO = {"sensor_scale"}


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class PhysicsRanges:
    """Uniform ranges, one per physical quantity (``(x, x)`` fixes it, e.g. to switch one off).

    Attributes:
        tip_friction: scale of the tips' sliding friction (silicone on polyamide).
        tip_torsion: scale of the tips' torsional friction (contact patch size).
        ball_mass: ball mass, kg.
        ball_com_offset: largest centre-of-mass offset from the ball's centre per axis, m.
        ball_radius: ball radius, m.
        actuator_stiffness: scale of each actor's position gain ``kp``.
        actuator_force: scale of each actor's force limit (supply pressure).
        actuator_lag: scale of each actor's time constant (valve and tube volume).
        joint_damping: scale of each actor's joint damping (bellows).
        control_period: seconds per action, rounded to whole physics steps.
        sensor_scale: scale of every error magnitude of the sensor profile.
        imu_latency: IMU latency, s (replaces the profile's where the profile samples the IMU).
        push_rate: random pushes on the ball per second (a Poisson process).
        push_force: force of one push, N, for ``push_duration`` s, in a uniformly random
            direction.
        push_duration: how long one push lasts, s.
    """

    tip_friction: Interval = (0.7, 1.3)
    tip_torsion: Interval = (0.5, 2.0)
    ball_mass: Interval = (0.08, 0.13)
    ball_com_offset: float = 0.002
    ball_radius: Interval = (0.0395, 0.0405)
    actuator_stiffness: Interval = (0.8, 1.2)
    actuator_force: Interval = (0.83, 1.17)
    actuator_lag: Interval = (0.7, 1.5)
    joint_damping: Interval = (0.7, 1.3)
    control_period: Interval = (0.2, 0.5)
    sensor_scale: Interval = (0.5, 1.5)
    imu_latency: Interval = (0.02, 0.08)
    push_rate: float = 0.1
    push_force: float = 0.2
    push_duration: float = 0.02

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(f.default, tuple):
                if not (isinstance(value, (tuple, list)) and len(value) == 2):
                    raise ValueError(
                        f"PhysicsRanges.{f.name}={value!r} must be a range (low, high), "
                        f"like {list(f.default)}"
                    )
                if not all(_finite(v) for v in value):
                    raise ValueError(f"PhysicsRanges.{f.name}={value!r}: finite numbers only")
                low, high = float(value[0]), float(value[1])
                if not 0 <= low <= high:
                    raise ValueError(
                        f"PhysicsRanges.{f.name}=({low}, {high}) needs 0 <= low <= high"
                    )
                if low == 0 and f.name not in _MAY_BE_ZERO:
                    raise ValueError(f"PhysicsRanges.{f.name} low end must be > 0, got {low}")
                object.__setattr__(self, f.name, (low, high))
            elif not (_finite(value) and value >= 0):
                raise ValueError(
                    f"PhysicsRanges.{f.name}={value!r} must be one finite number >= 0, "
                    f"like {f.default}"
                )

    def sample(self, rng: np.random.Generator) -> PhysicsSample:
        """One draw of every quantity (per-actor quantities per actor)."""

        def u(name: str, size: int | None = None) -> Any:
            low, high = getattr(self, name)
            return rng.uniform(low, high, size)

        return PhysicsSample(
            tip_friction=float(u("tip_friction")),
            tip_torsion=float(u("tip_torsion")),
            ball_mass=float(u("ball_mass")),
            ball_com_offset=_xyz(rng.uniform(-self.ball_com_offset, self.ball_com_offset, 3)),
            ball_radius=float(u("ball_radius")),
            actuator_stiffness=tuple(float(v) for v in u("actuator_stiffness", N_ACTORS)),
            actuator_force=tuple(float(v) for v in u("actuator_force", N_ACTORS)),
            actuator_lag=tuple(float(v) for v in u("actuator_lag", N_ACTORS)),
            joint_damping=tuple(float(v) for v in u("joint_damping", N_ACTORS)),
            control_period=float(u("control_period")),
            sensor_scale=float(u("sensor_scale")),
            imu_latency=float(u("imu_latency")),
            push_rate=self.push_rate,
            push_force=self.push_force,
            push_duration=self.push_duration,
        )

    def only(self, name: str, value: float | Interval) -> PhysicsRanges:
        """The nominal model except ``name``, set to ``value`` (a one-at-a-time perturbation)."""
        change: dict[str, Any] = {name: value}
        return replace(NOMINAL, **change)

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PhysicsRanges:
        """Ranges from a mapping of field names (missing ones keep their defaults)."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(
                f"unknown randomisation keys {sorted(unknown)}; known: {sorted(known)}"
            )
        values: dict[str, Any] = {
            k: tuple(v) if isinstance(v, list) else v for k, v in data.items()
        }
        return cls(**values)


def _xyz(values: NDArray[np.float64]) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in values)
    return (x, y, z)


@dataclass(frozen=True)
class PhysicsSample:
    """One drawn gripper: what :meth:`MujocoBackend.randomize` applies (see the ranges)."""

    tip_friction: float = 1.0
    tip_torsion: float = 1.0
    ball_mass: float | None = None  # None: the model's
    ball_com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ball_radius: float | None = None  # None: the model's
    actuator_stiffness: tuple[float, ...] = field(default=(1.0,) * N_ACTORS)
    actuator_force: tuple[float, ...] = field(default=(1.0,) * N_ACTORS)
    actuator_lag: tuple[float, ...] = field(default=(1.0,) * N_ACTORS)
    joint_damping: tuple[float, ...] = field(default=(1.0,) * N_ACTORS)
    control_period: float | None = None  # None: the backend's
    sensor_scale: float = 1.0
    imu_latency: float | None = None  # None: the profile's
    push_rate: float = 0.0
    push_force: float = 0.0
    push_duration: float = 0.02

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values (for ``info`` and the run folder)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


#: A range set that draws the nominal model every time (the base of one-at-a-time perturbations).
NOMINAL = PhysicsRanges(
    tip_friction=(1.0, 1.0),
    tip_torsion=(1.0, 1.0),
    ball_mass=(0.1, 0.1),
    ball_com_offset=0.0,
    ball_radius=(0.04, 0.04),
    actuator_stiffness=(1.0, 1.0),
    actuator_force=(1.0, 1.0),
    actuator_lag=(1.0, 1.0),
    joint_damping=(1.0, 1.0),
    control_period=(0.2, 0.2),
    sensor_scale=(1.0, 1.0),
    imu_latency=(SENSOR_PROFILES["realistic"].imu_latency,) * 2,
    push_rate=0.0,
)


def require_randomizable(backend: Any, ranges: PhysicsRanges | None) -> None:
    """Refuse ranges for a backend that cannot apply them (the real gripper)."""
    if ranges is not None and not getattr(backend, "supports_randomization", False):
        raise ValueError(
            f"{type(backend).__name__} cannot be randomised (the real gripper is its own "
            "randomisation); drop randomize="
        )


def draw_physics(backend: Any, ranges: PhysicsRanges, rng: np.random.Generator) -> dict:
    """Draw one gripper from ``ranges`` with ``rng``, give it to ``backend``; its values."""
    sample = ranges.sample(rng)
    backend.randomize(sample)
    return sample.to_dict()


def physics_ranges(
    randomize: bool | str | dict[str, Any] | PhysicsRanges | None,
) -> PhysicsRanges | None:
    """Ranges from an env argument: False/None (off), True or ``"default"``, a dict, or ranges."""
    if randomize is None or randomize is False:
        return None
    if randomize is True or randomize == "default":
        return PhysicsRanges()
    if isinstance(randomize, PhysicsRanges):
        return randomize
    if isinstance(randomize, dict):
        return PhysicsRanges.from_dict(randomize)
    raise ValueError(
        f"randomize={randomize!r} must be True/False, 'default', a dict of ranges or PhysicsRanges"
    )
