"""Backends: the gripper behind one interface (simulation, CAN hardware)."""

from dexgrip.backends.base import Backend, GripperState, GroundTruth, HardwareError
from dexgrip.backends.mujoco_backend import REALISTIC_NOISE, MujocoBackend, SensorNoise
from dexgrip.backends.randomization import NOMINAL, PhysicsRanges, PhysicsSample
from dexgrip.backends.sensors import SENSOR_PROFILES, SensorProfile

__all__ = [
    "NOMINAL",
    "REALISTIC_NOISE",
    "SENSOR_PROFILES",
    "Backend",
    "GripperState",
    "GroundTruth",
    "HardwareError",
    "MujocoBackend",
    "PhysicsRanges",
    "PhysicsSample",
    "SensorNoise",
    "SensorProfile",
]
