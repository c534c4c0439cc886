"""The CAN contract between the PC and the CECX controller: wire constants and the frame codec.

Every wire constant lives here, in one table, next to the DBC file ``gripper.dbc`` that defines
the frame layout. Frames are encoded and decoded with cantools from that DBC; this module adds
typed enums for the IDs and the enumerated/bit-field signals, the scaling constants, and a
version check so that a DBC of another protocol version is refused. See ``docs/can_protocol.md``.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar, cast

import can
import cantools
import numpy as np
from cantools.database.can import Database
from cantools.database.can import Message as DbcMessage
from numpy.typing import ArrayLike, NDArray

from dexgrip.constants import ACTORS_PER_FINGER, N_FINGERS, POSTURES

#: The protocol this code speaks; the DBC's ``VERSION`` string must be ``"dexgrip-can M.m"``.
PROTOCOL_NAME = "dexgrip-can"
PROTOCOL_VERSION: tuple[int, int] = (2, 0)
#: The DBC shipped inside the package.
DBC_PATH = Path(__file__).resolve().with_name("gripper.dbc")

#: Actor positions and targets: int16 in units of 1e-4 rad (+-3.2767 rad).
POSITION_SCALE = 1e-4
POSITION_MIN = -32768 * POSITION_SCALE
POSITION_MAX = 32767 * POSITION_SCALE
#: IR height: uint16 in units of 1e-5 m (0 .. 0.65535 m).
HEIGHT_SCALE = 1e-5
HEIGHT_MAX = 65535 * HEIGHT_SCALE
#: Command age: uint16 in ms (saturates at 65.535 s).
AGE_SCALE = 1e-3
AGE_MAX = 65535 * AGE_SCALE
#: Gyro: int16 in 1e-3 rad/s; accel: int16 in 2e-3 m/s^2.
GYRO_SCALE = 1e-3
ACCEL_SCALE = 2e-3
#: Rolling counters are 8 bit; IMU sample counters 16 bit.
COUNTER_MODULO = 256
SAMPLE_MODULO = 65536
#: Counter value reserved for "nothing received since boot": the controller boots its echoes at
#: 0, the PC never sends 0 (its counters run 1, 2, .., 255, 1, ..).
COUNTER_NONE = 0


class FrameId(enum.IntEnum):
    """11-bit identifiers. Not CANopen: they avoid CANopen's fixed-function IDs (NMT 0x000, SYNC
    0x080, EMCY 0x081-0x0FF, TIME 0x100, SDO 0x581-0x67F, NMT heartbeat 0x701-0x77F, LSS
    0x7E4/0x7E5); the feedback and command frames lie in the default PDO ranges of nodes 1-9."""

    EMERGENCY_STOP = 0x010
    FINGER_FEEDBACK_1 = 0x181
    FINGER_FEEDBACK_2 = 0x182
    FINGER_FEEDBACK_3 = 0x183
    FINGER_FEEDBACK_4 = 0x184
    IMU_QUAT = 0x185
    IMU_EULER = 0x186
    IMU_GYRO = 0x187
    IMU_ACCEL = 0x188
    CONTROLLER_STATUS = 0x189  # highest ID of the feedback burst: arbitration sends it last
    FINGER_COMMAND_1 = 0x201
    FINGER_COMMAND_2 = 0x202
    FINGER_COMMAND_3 = 0x203
    FINGER_COMMAND_4 = 0x204
    RESET_REQUEST = 0x301
    RESET_QUAT = 0x302
    PC_HEARTBEAT = 0x6F1
    CONTROLLER_HEARTBEAT = 0x6F2


#: DBC message name of every frame.
FRAME_NAMES: dict[FrameId, str] = {
    FrameId.EMERGENCY_STOP: "EmergencyStop",
    **{FrameId(0x181 + i): f"FingerFeedback{i + 1}" for i in range(N_FINGERS)},
    FrameId.CONTROLLER_STATUS: "ControllerStatus",
    FrameId.IMU_QUAT: "ImuQuat",
    FrameId.IMU_EULER: "ImuEuler",
    FrameId.IMU_GYRO: "ImuGyro",
    FrameId.IMU_ACCEL: "ImuAccel",
    **{FrameId(0x201 + i): f"FingerCommand{i + 1}" for i in range(N_FINGERS)},
    FrameId.RESET_REQUEST: "ResetRequest",
    FrameId.RESET_QUAT: "ResetQuat",
    FrameId.PC_HEARTBEAT: "PcHeartbeat",
    FrameId.CONTROLLER_HEARTBEAT: "ControllerHeartbeat",
}
FINGER_COMMAND_IDS: tuple[FrameId, ...] = tuple(FrameId(0x201 + i) for i in range(N_FINGERS))
FINGER_FEEDBACK_IDS: tuple[FrameId, ...] = tuple(FrameId(0x181 + i) for i in range(N_FINGERS))
IMU_IDS: tuple[FrameId, ...] = (
    FrameId.IMU_QUAT,
    FrameId.IMU_EULER,
    FrameId.IMU_GYRO,
    FrameId.IMU_ACCEL,
)
#: Frames the PC sends and the controller sends.
PC_TX_IDS = frozenset(
    {*FINGER_COMMAND_IDS, FrameId.RESET_REQUEST, FrameId.RESET_QUAT, FrameId.PC_HEARTBEAT}
    | {FrameId.EMERGENCY_STOP}
)
CONTROLLER_TX_IDS = frozenset(
    {*FINGER_FEEDBACK_IDS, FrameId.CONTROLLER_STATUS, *IMU_IDS, FrameId.CONTROLLER_HEARTBEAT}
    | {FrameId.EMERGENCY_STOP}
)


class ControllerState(enum.IntEnum):
    """``ControllerStatus.State`` and ``ControllerHeartbeat.State``."""

    BOOT = 0  # starting up, feedback may be missing
    READY = 1  # feedback flowing, holding measured positions, waiting for POSITION commands
    ACTIVE = 2  # following the PC's targets
    HOLD = 3  # watchdog tripped: holding the positions measured at the trip, fault bit set
    FAULT = 4  # pressure, sensor, encoder or program fault: valves closed, holding
    ESTOP = 5  # emergency stop latched; released per source (see docs/can_protocol.md)
    RESETTING = 6  # moving to a posture after a ResetRequest


class PcState(enum.IntEnum):
    """``PcHeartbeat.State``."""

    CONFIGURED = 1  # bus open, reading feedback, not commanding
    ACTIVE = 2  # sending commands
    STOPPING = 3  # shutting down (sent by close())
    ESTOP = 4  # the PC's own emergency stop is latched: the controller must be in ESTOP
    HOLD = 5  # the PC holds after an error or a stop from another source, not commanding


class Mode(enum.IntEnum):
    """``FingerCommand.Mode``: what the controller does with the targets."""

    IDLE = 0  # not commanding: ACTIVE -> READY, the targets in force stay, targets ignored
    POSITION = 1  # follow the targets (in ACTIVE; READY -> ACTIVE needs FaultReset=1)
    HOLD = 2  # PC-requested safe hold after an error: like IDLE, logged as a hold


class EStopAction(enum.IntEnum):
    """``EmergencyStop.Action``."""

    STOP = 1
    RESET = 2


class EStopSource(enum.IntEnum):
    """``EmergencyStop.Source`` and ``ControllerStatus.StopSource`` (NONE: no stop latched)."""

    NONE = 0
    PC = 1
    CONTROLLER = 2
    OPERATOR = 3


class EStopReason(enum.IntEnum):
    """``EmergencyStop.Reason``."""

    NONE = 0
    USER = 1
    WATCHDOG = 2
    FAULT = 3
    BUTTON = 4


class FingerStatus(enum.IntFlag):
    """``FingerFeedback.Status`` bits."""

    IN_POSITION = 1  # all three actors within the controller's position tolerance
    AT_LIMIT = 2  # an actor sits at its mechanical limit
    TARGET_CLIPPED = 4  # the controller clipped a target to its own limits
    ENCODER_FAULT = 8  # an encoder reading is implausible
    HOLDING = 16  # the finger holds (READY, HOLD, ESTOP), not following targets


class Fault(enum.IntFlag):
    """``ControllerStatus.Faults`` bits (latched until cleared by FaultReset or an e-stop reset)."""

    COMMAND_WATCHDOG = 1  # no command frame within the controller's command timeout
    HEARTBEAT_WATCHDOG = 2  # no PC heartbeat within the heartbeat timeout
    EMERGENCY_STOP = 4  # an emergency stop is latched
    PRESSURE_LOW = 8  # supply pressure below 2.5 bar
    IR_SENSOR = 16  # the infrared height sensor failed
    INTERNAL = 32  # controller program fault (cleared only by a restart)
    ENCODER = 64  # a finger reports ENCODER_FAULT


#: Faults that put the controller into FAULT (valves closed, holding) while active.
HARDWARE_FAULTS = Fault.PRESSURE_LOW | Fault.IR_SENSOR | Fault.INTERNAL | Fault.ENCODER


class ResetFlag(enum.IntFlag):
    """``ResetRequest.Flags`` bits."""

    HAS_QUAT = 1  # a ResetQuat frame precedes this request (simulation only)
    HAS_SEED = 2  # Seed is valid (simulation only)


#: Posture numbers on the wire = index in :data:`dexgrip.constants.POSTURES`.
POSTURE_CODES: dict[str, int] = {name: i for i, name in enumerate(POSTURES)}


class ProtocolError(ValueError):
    """A frame or DBC does not follow the contract."""


class MalformedFrame(ProtocolError):
    """A frame with a known ID but the wrong length, flags or content."""


class UnknownFrame(ProtocolError):
    """A frame whose ID is not in the contract (or an extended / remote / error frame)."""


_VERSION_RE = re.compile(rf"^{re.escape(PROTOCOL_NAME)} (\d+)\.(\d+)$")


def parse_version(version: str | None) -> tuple[int, int]:
    """``(major, minor)`` of a DBC ``VERSION`` string ``"dexgrip-can M.m"``."""
    match = _VERSION_RE.match((version or "").strip())
    if not match:
        raise ProtocolError(
            f"DBC VERSION {version!r} is not {PROTOCOL_NAME!r} followed by 'major.minor'"
        )
    return int(match.group(1)), int(match.group(2))


_E = TypeVar("_E", bound=enum.IntEnum)


def enum_member(kind: type[_E], value: float) -> _E:
    """The member of ``kind`` for a decoded signal value; an unknown value reads as the member
    0 (or the first member where 0 is none), never an exception."""
    try:
        return kind(int(value))
    except ValueError:
        return kind(0) if 0 in kind._value2member_map_ else next(iter(kind))


def load_database(path: str | Path | None = None) -> Database:
    """Load the DBC (the shipped one by default) and check it speaks :data:`PROTOCOL_VERSION`.

    Raises ``ProtocolError`` for a DBC of another major version or with missing frames.
    """
    path = Path(path) if path is not None else DBC_PATH
    if not path.is_file():
        raise FileNotFoundError(f"DBC file {path} not found; reinstall dexgrip")
    db = cantools.database.load_file(str(path), database_format="dbc")
    if not isinstance(db, Database):  # pragma: no cover - a DBC file loads as a CAN database
        raise ProtocolError(f"{path} is not a CAN database")
    major, minor = parse_version(db.version)
    if major != PROTOCOL_VERSION[0]:
        raise ProtocolError(
            f"{path} is protocol {PROTOCOL_NAME} {major}.{minor}, this dexgrip speaks "
            f"{PROTOCOL_VERSION[0]}.{PROTOCOL_VERSION[1]}: use the DBC shipped with dexgrip "
            "or upgrade the package"
        )
    for frame_id, name in FRAME_NAMES.items():
        try:
            msg = db.get_message_by_frame_id(int(frame_id))
        except KeyError:
            raise ProtocolError(f"{path} lacks frame {name} (0x{int(frame_id):03X})") from None
        if msg.name != name or msg.is_extended_frame:
            raise ProtocolError(f"{path}: 0x{int(frame_id):03X} must be standard frame {name}")
    return db


@dataclass(frozen=True)
class Decoded:
    """One decoded frame: its ID, its signals (physical units, enums as ints), receive time."""

    frame_id: FrameId
    signals: dict[str, float]
    timestamp: float


class Codec:
    """Encode and decode the contract's frames with cantools, from one DBC.

    Decoding never raises anything but :class:`MalformedFrame` / :class:`UnknownFrame`, so a
    receive thread can count and drop bad frames.
    """

    def __init__(self, dbc_path: str | Path | None = None) -> None:
        self.db = load_database(dbc_path)
        self.version: tuple[int, int] = parse_version(self.db.version)
        self._by_id: dict[int, DbcMessage] = {
            int(fid): self.db.get_message_by_frame_id(int(fid)) for fid in FrameId
        }

    # --- generic ------------------------------------------------------------------------
    def encode(self, frame_id: FrameId, signals: Mapping[str, Any]) -> can.Message:
        """A standard-ID ``can.Message``; raises ``ProtocolError`` for out-of-range values."""
        spec = self._by_id[int(frame_id)]
        try:
            data = spec.encode(dict(signals), scaling=True, padding=False, strict=True)
        except (cantools.database.EncodeError, KeyError, ValueError) as exc:
            raise ProtocolError(f"cannot encode {spec.name}: {exc}") from exc
        return can.Message(
            arbitration_id=int(frame_id), data=data, is_extended_id=False, dlc=spec.length
        )

    def decode(self, msg: can.Message) -> Decoded:
        """Decode a received frame (scaled values, enums as plain ints)."""
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            kind = (
                "error" if msg.is_error_frame else "remote" if msg.is_remote_frame else "extended"
            )
            raise UnknownFrame(f"ignored {kind} frame 0x{msg.arbitration_id:X}")
        spec = self._by_id.get(msg.arbitration_id)
        if spec is None:
            raise UnknownFrame(f"unknown frame ID 0x{msg.arbitration_id:03X}")
        data = bytes(msg.data)
        if len(data) != spec.length:
            raise MalformedFrame(
                f"{spec.name} (0x{msg.arbitration_id:03X}) has {len(data)} data bytes, "
                f"expected {spec.length}"
            )
        try:
            signals = spec.decode(data, decode_choices=False, scaling=True)
        except (cantools.database.DecodeError, ValueError) as exc:  # pragma: no cover - length ok
            raise MalformedFrame(f"{spec.name}: {exc}") from exc
        if not isinstance(signals, dict):  # pragma: no cover - multiplexed frames only
            raise MalformedFrame(f"{spec.name}: not a plain frame")
        # decode_choices=False: every value is a number (enums as ints)
        values = cast(dict[str, float], signals)
        return Decoded(FrameId(msg.arbitration_id), dict(values), float(msg.timestamp))

    def frame_length(self, frame_id: FrameId) -> int:
        """DLC of a frame, bytes."""
        return int(self._by_id[int(frame_id)].length)

    # --- typed helpers ------------------------------------------------------------------
    def finger_command(
        self,
        finger: int,
        targets: ArrayLike,
        counter: int,
        mode: Mode = Mode.POSITION,
        fault_reset: bool = False,
    ) -> can.Message:
        """Command frame of finger 1..4 with 3 targets in radians."""
        t = np.asarray(targets, dtype=np.float64)
        if t.shape != (ACTORS_PER_FINGER,):
            raise ProtocolError(f"a finger command takes {ACTORS_PER_FINGER} targets")
        return self.encode(
            FINGER_COMMAND_IDS[finger - 1],
            {
                "Target1": float(t[0]),
                "Target2": float(t[1]),
                "Target3": float(t[2]),
                "Counter": counter % COUNTER_MODULO,
                "Mode": int(mode),
                "FaultReset": int(bool(fault_reset)),
            },
        )

    def finger_feedback(
        self, finger: int, positions: ArrayLike, echo: int, status: int
    ) -> can.Message:
        """Feedback frame of finger 1..4; positions saturate at the encodable range."""
        p = saturate_positions(positions)
        return self.encode(
            FINGER_FEEDBACK_IDS[finger - 1],
            {
                "Position1": float(p[0]),
                "Position2": float(p[1]),
                "Position3": float(p[2]),
                "CounterEcho": echo % COUNTER_MODULO,
                "Status": int(status) & 0xFF,
            },
        )

    def controller_status(
        self,
        height: float,
        faults: int,
        state: ControllerState,
        echo: int,
        command_age: float,
        tick: int,
        stop_source: int = 0,
    ) -> can.Message:
        """Status frame; height (m) and age (s) saturate at their encodable ranges."""
        return self.encode(
            FrameId.CONTROLLER_STATUS,
            {
                "IrHeight": quantize(height, HEIGHT_SCALE, 0.0, HEIGHT_MAX),
                "Faults": int(faults) & 0xFF,
                "State": int(state),
                "CounterEcho": echo % COUNTER_MODULO,
                "CommandAge": quantize(command_age, AGE_SCALE, 0.0, AGE_MAX),
                "Tick": tick % COUNTER_MODULO,
                "StopSource": int(stop_source),
            },
        )

    def imu_frames(
        self,
        quat: ArrayLike,
        euler: ArrayLike,
        gyro: ArrayLike,
        accel: ArrayLike,
        sample: int,
    ) -> list[can.Message]:
        """The four IMU frames of one sample (quat, Euler, gyro, accel), values saturated."""
        q = np.clip(np.asarray(quat, dtype=np.float64), -1.0, 1.0)
        e = saturate_positions(euler)
        g = np.clip(np.asarray(gyro, dtype=np.float64), -32.768, 32.767)
        a = np.clip(np.asarray(accel, dtype=np.float64), -65.536, 65.534)
        s = sample % SAMPLE_MODULO
        return [
            self.encode(
                FrameId.IMU_QUAT, dict(zip(("QuatW", "QuatX", "QuatY", "QuatZ"), q, strict=True))
            ),
            self.encode(FrameId.IMU_EULER, {"Roll": e[0], "Pitch": e[1], "Yaw": e[2], "Sample": s}),
            self.encode(
                FrameId.IMU_GYRO, {"GyroX": g[0], "GyroY": g[1], "GyroZ": g[2], "Sample": s}
            ),
            self.encode(
                FrameId.IMU_ACCEL, {"AccelX": a[0], "AccelY": a[1], "AccelZ": a[2], "Sample": s}
            ),
        ]

    def emergency_stop(
        self, action: EStopAction, source: EStopSource, reason: EStopReason, counter: int
    ) -> can.Message:
        """Emergency-stop frame (STOP or RESET)."""
        return self.encode(
            FrameId.EMERGENCY_STOP,
            {
                "Action": int(action),
                "Source": int(source),
                "Reason": int(reason),
                "Counter": counter % COUNTER_MODULO,
            },
        )

    def pc_heartbeat(self, state: PcState, counter: int, control_period: float) -> can.Message:
        """PC heartbeat with this code's protocol version and control period (s)."""
        return self.encode(
            FrameId.PC_HEARTBEAT,
            {
                "State": int(state),
                "VersionMajor": self.version[0],
                "VersionMinor": self.version[1],
                "Counter": counter % COUNTER_MODULO,
                "ControlPeriod": quantize(control_period, AGE_SCALE, 0.0, AGE_MAX),
            },
        )

    def controller_heartbeat(
        self,
        state: ControllerState,
        counter: int,
        version: tuple[int, int] | None = None,
        boot_id: int = 1,
    ) -> can.Message:
        """Controller heartbeat (``version`` overrides the DBC's, to test mismatches);
        ``boot_id`` (1..65535) is new at every boot of the controller."""
        major, minor = version if version is not None else self.version
        return self.encode(
            FrameId.CONTROLLER_HEARTBEAT,
            {
                "State": int(state),
                "VersionMajor": major,
                "VersionMinor": minor,
                "Counter": counter % COUNTER_MODULO,
                "BootId": int(boot_id),
            },
        )

    def reset_request(
        self, posture: str, counter: int, seed: int | None = None, has_quat: bool = False
    ) -> can.Message:
        """Ask the controller to move to ``posture``; it echoes ``counter`` when done."""
        if posture not in POSTURE_CODES:
            raise ProtocolError(f"posture {posture!r} has no wire code; known: {POSTURES}")
        flags = ResetFlag(0)
        if has_quat:
            flags |= ResetFlag.HAS_QUAT
        if seed is not None:
            flags |= ResetFlag.HAS_SEED
        return self.encode(
            FrameId.RESET_REQUEST,
            {
                "Posture": POSTURE_CODES[posture],
                "Flags": int(flags),
                "Counter": counter % COUNTER_MODULO,
                "Seed": 0 if seed is None else int(seed) % 2**32,
            },
        )

    def reset_quat(self, quat: ArrayLike) -> can.Message:
        """Initial ball orientation for a reset (simulation only), unit quaternion (w, x, y, z)."""
        q = np.asarray(quat, dtype=np.float64)
        q = q / np.linalg.norm(q)
        return self.encode(
            FrameId.RESET_QUAT, dict(zip(("QuatW", "QuatX", "QuatY", "QuatZ"), q, strict=True))
        )


def quantize(value: float, scale: float, low: float, high: float) -> float:
    """Clip ``value`` to ``[low, high]`` (for values the sender saturates by design)."""
    return float(min(max(float(value), low), high)) if np.isfinite(value) else low


def saturate_positions(values: ArrayLike) -> NDArray[np.float64]:
    """Clip radians to the int16 range of the position signals (NaN -> 0)."""
    v = np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0)
    return np.clip(v, POSITION_MIN, POSITION_MAX)


def frame_bits(dlc: int, *, worst_case_stuffing: bool = True) -> int:
    """Bits a classical standard-ID (11-bit) data frame of ``dlc`` bytes occupies on the bus.

    44 bits of frame (SOF, ID, RTR, IDE, r0, DLC, CRC, delimiters, ACK, EOF) + 8 per data byte
    + 3 bits interframe space; with ``worst_case_stuffing`` one stuff bit after every 4 bits of
    the stuffed span (SOF to CRC, 34 + 8 * dlc bits) beyond the first: 135 bits for 8 bytes.
    """
    if not 0 <= dlc <= 8:
        raise ValueError(f"classical CAN carries 0..8 data bytes, got {dlc}")
    bits = 47 + 8 * dlc
    if worst_case_stuffing:
        bits += (34 + 8 * dlc - 1) // 4
    return bits


def bits_per_cycle(
    codec: Codec,
    control_period: float = 0.2,
    burst_rate: float = 50.0,
    imu_on_bus: bool = False,
    heartbeat_period: float = 0.1,
) -> dict[str, int]:
    """Worst-case bus bits in one control period, by sender.

    PC: one command set (4 FingerCommand) per cycle + heartbeats. Controller: ``burst_rate``
    feedback bursts per second (4 FingerFeedback + ControllerStatus, + the 4 IMU frames when
    ``imu_on_bus``, as with the simulated controller) + heartbeats.
    """

    def bits(fid: FrameId) -> int:
        return frame_bits(codec.frame_length(fid))

    heartbeats = control_period / heartbeat_period
    pc = sum(bits(f) for f in FINGER_COMMAND_IDS) + round(heartbeats * bits(FrameId.PC_HEARTBEAT))
    burst_ids = [*FINGER_FEEDBACK_IDS, FrameId.CONTROLLER_STATUS, *(IMU_IDS if imu_on_bus else ())]
    burst = sum(bits(f) for f in burst_ids)
    controller = round(burst_rate * control_period * burst) + round(
        heartbeats * bits(FrameId.CONTROLLER_HEARTBEAT)
    )
    return {"pc": pc, "controller": controller, "total": pc + controller, "burst": burst}


def counter_next(counter: int) -> int:
    """The next value of the PC's 8-bit rolling counter: 1..255, then 1 again (0 is reserved
    for :data:`COUNTER_NONE`)."""
    return counter % (COUNTER_MODULO - 1) + 1


def rolling_next(counter: int) -> int:
    """The next value of a plain 8-bit rolling counter (heartbeats, stop frames): 0..255."""
    return (counter + 1) % COUNTER_MODULO
