"""The gripper over CAN: the CECX controller contract, the IMU link, and a simulated controller.

* :mod:`~dexgrip.backends.can.protocol` - frame IDs and enums (one table), the cantools codec
  of ``gripper.dbc`` (shipped with the package);
* :class:`CanBackend` - the :class:`~dexgrip.backends.base.Backend` over any python-can bus;
* :mod:`~dexgrip.backends.can.imu` - IMU sources (:class:`SerialImu`, :class:`FakeImu`,
  :class:`CanBusImu`, :class:`NoImu`);
* :class:`SimulatedController` - the controller contract in Python over any backend;
* :mod:`~dexgrip.backends.can.recording` - BLF/ASC record and replay.

See ``docs/can_protocol.md``.
"""

from dexgrip.backends.can.backend import CanBackend, CanBackendConfig, sim_settings
from dexgrip.backends.can.imu import (
    CanBusImu,
    FakeImu,
    ImuSample,
    ImuSource,
    NoImu,
    SerialImu,
)
from dexgrip.backends.can.protocol import DBC_PATH, PROTOCOL_VERSION, Codec, FrameId
from dexgrip.backends.can.simulated_controller import ControllerConfig, SimulatedController

__all__ = [
    "DBC_PATH",
    "PROTOCOL_VERSION",
    "CanBackend",
    "CanBackendConfig",
    "CanBusImu",
    "Codec",
    "ControllerConfig",
    "FakeImu",
    "FrameId",
    "ImuSample",
    "ImuSource",
    "NoImu",
    "SerialImu",
    "SimulatedController",
    "sim_settings",
]
