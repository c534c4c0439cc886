"""The DBC contract and its cantools codec: IDs, enums, scaling, bad frames, versions."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from dexgrip.backends.can import protocol as p
from dexgrip.backends.can.protocol import (
    Codec,
    ControllerState,
    FrameId,
    MalformedFrame,
    Mode,
    ProtocolError,
    UnknownFrame,
)


@pytest.fixture(scope="module")
def codec() -> Codec:
    return Codec()


def test_dbc_ships_inside_the_package() -> None:
    res = importlib.resources.files("dexgrip.backends.can") / "gripper.dbc"
    assert res.is_file()
    assert Path(str(res)).resolve() == p.DBC_PATH


def test_dbc_version_and_frames_match_the_enum_table(codec: Codec) -> None:
    assert codec.version == p.PROTOCOL_VERSION
    db = codec.db
    assert {m.frame_id for m in db.messages} == {int(f) for f in FrameId}
    for fid, name in p.FRAME_NAMES.items():
        msg = db.get_message_by_frame_id(int(fid))
        assert msg.name == name
        assert not msg.is_extended_frame
        assert msg.frame_id < 0x800  # 11-bit
        assert msg.length <= 8  # classical CAN
    # the emergency stop has the lowest ID = the highest priority
    assert min(int(f) for f in FrameId) == FrameId.EMERGENCY_STOP
    # the status frame closes the feedback burst: highest controller-burst ID
    burst = [*p.FINGER_FEEDBACK_IDS, *p.IMU_IDS, FrameId.CONTROLLER_STATUS]
    assert max(burst) == FrameId.CONTROLLER_STATUS


@pytest.mark.parametrize(
    ("message", "signal", "enum"),
    [
        ("ControllerStatus", "State", ControllerState),
        ("ControllerHeartbeat", "State", ControllerState),
        ("FingerCommand1", "Mode", Mode),
        ("FingerCommand4", "Mode", Mode),
        ("EmergencyStop", "Action", p.EStopAction),
        ("EmergencyStop", "Source", p.EStopSource),
        ("EmergencyStop", "Reason", p.EStopReason),
        ("PcHeartbeat", "State", p.PcState),
    ],
)
def test_value_tables_match_enums(codec: Codec, message: str, signal: str, enum: type) -> None:
    sig = codec.db.get_message_by_name(message).get_signal_by_name(signal)
    choices = {int(k): str(v) for k, v in sig.choices.items()}
    assert choices == {int(e): e.name for e in enum}


def test_posture_table_matches_constants(codec: Codec) -> None:
    sig = codec.db.get_message_by_name("ResetRequest").get_signal_by_name("Posture")
    assert {str(v): int(k) for k, v in sig.choices.items()} == p.POSTURE_CODES


def test_finger_command_round_trip_and_resolution(codec: Codec) -> None:
    targets = np.array([0.12345, -1.5, 3.2767])
    msg = codec.finger_command(2, targets, counter=258, mode=Mode.POSITION, fault_reset=True)
    assert msg.arbitration_id == 0x202 and msg.dlc == 8 and not msg.is_extended_id
    d = codec.decode(msg)
    assert d.frame_id == FrameId.FINGER_COMMAND_2
    got = np.array([d.signals["Target1"], d.signals["Target2"], d.signals["Target3"]])
    np.testing.assert_allclose(got, targets, atol=p.POSITION_SCALE / 2 + 1e-12)
    assert d.signals["Counter"] == 2  # rolling 8-bit counter
    assert d.signals["Mode"] == Mode.POSITION and d.signals["FaultReset"] == 1


def test_feedback_status_imu_round_trip(codec: Codec) -> None:
    d = codec.decode(codec.finger_feedback(4, [0.1, -0.2, 9.0], echo=7, status=5))
    assert d.frame_id == FrameId.FINGER_FEEDBACK_4
    assert d.signals["Position3"] == pytest.approx(p.POSITION_MAX)  # saturated, not an error
    assert d.signals["CounterEcho"] == 7 and d.signals["Status"] == 5
    d = codec.decode(codec.controller_status(0.0123, 3, ControllerState.HOLD, 9, 0.2, 300))
    assert d.signals["IrHeight"] == pytest.approx(0.0123, abs=p.HEIGHT_SCALE)
    assert d.signals["State"] == ControllerState.HOLD and d.signals["Tick"] == 300 % 256
    assert d.signals["CommandAge"] == pytest.approx(0.2)
    q = np.array([0.5, -0.5, 0.5, 0.5])
    frames = codec.imu_frames(q, [0.1, -0.2, 3.1], [1.0, 2.0, -3.0], [0.0, 0.0, 9.81], 70000)
    assert [m.arbitration_id for m in frames] == list(p.IMU_IDS)
    dq = codec.decode(frames[0]).signals
    np.testing.assert_allclose([dq["QuatW"], dq["QuatX"], dq["QuatY"], dq["QuatZ"]], q, atol=4e-5)
    de = codec.decode(frames[1]).signals
    assert de["Yaw"] == pytest.approx(3.1, abs=1e-4) and de["Sample"] == 70000 % 65536
    assert codec.decode(frames[3]).signals["AccelZ"] == pytest.approx(9.81, abs=2e-3)


def test_out_of_range_is_an_error_not_a_wraparound(codec: Codec) -> None:
    with pytest.raises(ProtocolError, match="FingerCommand1"):
        codec.finger_command(1, [4.0, 0.0, 0.0], counter=0)
    with pytest.raises(ProtocolError):
        codec.encode(FrameId.PC_HEARTBEAT, {"State": 1})  # missing signals
    with pytest.raises(ProtocolError, match="posture"):
        codec.reset_request("upside_down", counter=1)


def test_bad_frames_raise_only_protocol_errors(codec: Codec) -> None:
    with pytest.raises(MalformedFrame, match="3 data bytes, expected 8"):
        codec.decode(can.Message(arbitration_id=0x181, data=b"\x00\x01\x02", is_extended_id=False))
    with pytest.raises(MalformedFrame):
        codec.decode(can.Message(arbitration_id=0x189, data=bytes(9), is_extended_id=False))
    with pytest.raises(UnknownFrame, match="0x555"):
        codec.decode(can.Message(arbitration_id=0x555, data=bytes(8), is_extended_id=False))
    with pytest.raises(UnknownFrame, match="extended"):
        codec.decode(can.Message(arbitration_id=0x181, data=bytes(8), is_extended_id=True))
    with pytest.raises(UnknownFrame, match="remote"):
        codec.decode(
            can.Message(arbitration_id=0x181, is_remote_frame=True, dlc=8, is_extended_id=False)
        )


def test_dbc_of_another_version_is_refused(tmp_path: Path) -> None:
    text = p.DBC_PATH.read_text()
    other = tmp_path / "v3.dbc"
    other.write_text(text.replace('VERSION "dexgrip-can 2.0"', 'VERSION "dexgrip-can 3.0"'))
    with pytest.raises(ProtocolError, match=r"3\.0, this dexgrip speaks 2\.0"):
        Codec(other)
    minor = tmp_path / "v2_3.dbc"
    minor.write_text(text.replace('VERSION "dexgrip-can 2.0"', 'VERSION "dexgrip-can 2.3"'))
    assert Codec(minor).version == (2, 3)  # minor versions only add frames
    foreign = tmp_path / "foreign.dbc"
    foreign.write_text(text.replace('VERSION "dexgrip-can 2.0"', 'VERSION "vendor 7"'))
    with pytest.raises(ProtocolError, match="not 'dexgrip-can'"):
        Codec(foreign)


def test_dbc_missing_a_frame_is_refused(tmp_path: Path) -> None:
    db = cantools.database.load_file(str(p.DBC_PATH))
    db.messages[:] = [m for m in db.messages if m.name != "ControllerStatus"]
    path = tmp_path / "partial.dbc"
    path.write_text(db.as_dbc_string())
    with pytest.raises(ProtocolError, match="ControllerStatus"):
        Codec(path)
    with pytest.raises(FileNotFoundError):
        Codec(tmp_path / "nope.dbc")


def test_pc_counter_skips_the_reserved_none_value() -> None:
    assert p.counter_next(255) == 1 and p.counter_next(0) == 1 and p.counter_next(1) == 2
    seen = {p.counter_next(c) for c in range(256)}
    assert p.COUNTER_NONE not in seen and seen == set(range(1, 256))
    assert p.rolling_next(255) == 0


def test_frame_bits_worst_case() -> None:
    assert p.frame_bits(8) == 135  # the textbook worst case for an 8-byte standard frame
    assert p.frame_bits(8, worst_case_stuffing=False) == 111
    assert p.frame_bits(0) == 55
    with pytest.raises(ValueError):
        p.frame_bits(9)


def test_bus_load_per_control_cycle(codec: Codec) -> None:
    hw = p.bits_per_cycle(codec, control_period=0.2, burst_rate=50.0, imu_on_bus=False)
    assert hw == {"pc": 770, "controller": 6980, "total": 7750, "burst": 675}
    sim = p.bits_per_cycle(codec, control_period=0.2, burst_rate=50.0, imu_on_bus=True)
    assert sim["total"] == 13150
    assert sim["total"] / 0.2 / 500_000 < 0.15  # < 15 % of a 500 kbit/s bus
