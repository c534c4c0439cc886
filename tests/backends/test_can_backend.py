"""CanBackend against the SimulatedController on a virtual bus: lifecycle, limits, timing, input."""

from __future__ import annotations

import time
from collections.abc import Iterator

import can
import numpy as np
import pytest

from dexgrip.backends.base import HardwareError
from dexgrip.backends.can import CanBackend, SimulatedController
from dexgrip.backends.can.protocol import (
    FINGER_COMMAND_IDS,
    Codec,
    ControllerState,
    FingerStatus,
    FrameId,
    Mode,
)
from dexgrip.backends.can.testing import (
    ThreadGuard,
    ToyGripper,
    sim_rig,
    toy_postures,
    unique_channel,
)
from dexgrip.constants import N_ACTORS

pytestmark = pytest.mark.timeout(30)


@pytest.fixture(autouse=True)
def no_thread_left() -> Iterator[None]:
    with ThreadGuard():
        yield


def drain(bus: can.BusABC) -> list[can.Message]:
    out = []
    while (msg := bus.recv(timeout=0)) is not None:
        out.append(msg)
    return out


def test_configure_sends_no_commands_and_activate_holds_measured_positions() -> None:
    channel = unique_channel()
    toy = ToyGripper()
    with (
        SimulatedController(toy, interface="virtual", channel=channel),
        can.Bus(interface="virtual", channel=channel) as spy,
    ):
        with CanBackend("virtual", channel) as be:
            assert not be.active
            state = be.read()  # feedback readable while only configured
            assert np.isfinite(state.actor_positions).all()
            ids = {m.arbitration_id for m in drain(spy)}
            assert FrameId.PC_HEARTBEAT in ids
            assert not ids & set(FINGER_COMMAND_IDS)  # configure: no commands
            measured = state.actor_positions
            be.activate()
            assert be.active
            codec = Codec()
            first = [codec.decode(m) for m in drain(spy) if m.arbitration_id in FINGER_COMMAND_IDS][
                :4
            ]
            assert [d.frame_id for d in first] == list(FINGER_COMMAND_IDS)
            sent = np.concatenate(
                [[d.signals["Target1"], d.signals["Target2"], d.signals["Target3"]] for d in first]
            )
            np.testing.assert_allclose(sent, measured, atol=1e-4)
            assert all(d.signals["Mode"] == Mode.POSITION for d in first)
            be.deactivate()
            assert not be.active
            with pytest.raises(HardwareError, match="not active"):
                be.command(measured)
        assert toy.advances == 0  # activation does not advance a lock-step controller


def test_reset_reaches_the_controller_with_posture_quat_and_seed() -> None:
    toy = ToyGripper()
    with sim_rig(toy) as (ctl, be):
        q = np.array([0.0, 1.0, 0.0, 0.0])
        state = be.reset("grasp", ball_quat=q, seed=5)
        assert be.active and state.step == 0
        grasp = toy_postures()["grasp"]
        np.testing.assert_allclose(state.actor_positions, grasp, atol=1e-4)
        np.testing.assert_allclose(np.abs(state.ball_quat), q, atol=1e-4)
        assert state.ball_height == pytest.approx(0.02 + 0.01 * grasp[1::3].mean(), abs=2e-5)
        assert toy.resets == 2  # start + this reset
        assert ctl.state == ControllerState.ACTIVE
        with pytest.raises(ValueError, match="unknown posture"):
            be.reset("folded")


def test_command_clips_to_limits_and_rate_limits_per_cycle() -> None:
    with sim_rig(backend={"max_step": 0.1}) as (ctl, be):
        s = be.reset("rest")
        want = s.actor_positions + 5.0  # far beyond the limits
        sent = be.command(want)
        np.testing.assert_allclose(
            sent, np.minimum(s.actor_positions + 0.1, be.actor_high), atol=1e-4
        )
        state = be.advance()
        np.testing.assert_allclose(state.actor_targets, sent)
        np.testing.assert_allclose(ctl._targets, sent, atol=1e-4)  # what the controller got
        for _ in range(40):
            sent = be.command(want)
            be.advance()
        np.testing.assert_allclose(sent, be.actor_high)  # clipped to the limits in the end
        assert be.stats["rate_limited_commands"] >= 1
        assert state.step == 1


def test_nan_and_wrong_shape_commands_change_nothing() -> None:
    with sim_rig() as (_ctl, be):
        s = be.reset("grasp")
        before = be._counter
        bad = s.actor_positions.copy()
        bad[4] = np.nan
        with pytest.raises(ValueError, match="finger2_swing"):
            be.command(bad)
        with pytest.raises(ValueError, match="shape"):
            be.command(np.zeros(N_ACTORS + 1))
        with pytest.raises(ValueError):
            be.command(np.full(N_ACTORS, np.inf))
        assert be._counter == before  # nothing was sent
        state = be.advance()
        np.testing.assert_allclose(state.actor_targets, s.actor_targets)


def test_advance_waits_for_controller_time_not_wall_time() -> None:
    """Lock-step: one advance = one control period of controller time, as fast as the physics."""
    toy = ToyGripper(control_period=0.05)
    with sim_rig(toy, backend={"control_period": 0.2}) as (ctl, be):
        be.reset("rest")
        t0 = ctl.time
        start = time.perf_counter()
        for _ in range(10):
            be.advance()
        wall = time.perf_counter() - start
        assert ctl.time - t0 == pytest.approx(10 * 0.2)  # 4 ticks of 0.05 s per advance
        assert wall < 10 * 0.2  # faster than real time
        assert toy.advances >= 40


def test_deterministic_over_the_bus() -> None:
    def run() -> np.ndarray:
        with sim_rig() as (_ctl, be):
            s = be.reset("grasp", seed=1)
            out = []
            for i in range(8):
                be.command(s.actor_positions + 0.05 * np.sin(i + np.arange(N_ACTORS)))
                s = be.advance()
                out.append(np.concatenate([s.actor_positions, s.ball_euler, [s.ball_height]]))
            return np.array(out)

    np.testing.assert_array_equal(run(), run())


def test_real_time_mode_ticks_at_a_fixed_rate() -> None:
    toy = ToyGripper(control_period=0.02)
    with sim_rig(toy, controller={"time_scale": 1.0}, backend={"control_period": 0.06}) as (
        ctl,
        be,
    ):
        be.reset("rest")
        ticks = ctl.ticks
        assert ctl.wait_until(lambda c: c.ticks >= ticks + 3, timeout=2.0)  # ticks without commands
        start = time.perf_counter()
        for _ in range(3):
            be.advance()
        wall = time.perf_counter() - start
        assert wall >= 3 * 0.06 * 0.8  # real time: an advance lasts a control period


def test_slowed_controller_paces_the_backend_and_cycle_timeout_bounds_it() -> None:
    toy = ToyGripper(control_period=0.02)
    slow = {"time_scale": 4.0}  # 4x slower than real time: 0.08 s wall per 0.02 s tick
    with sim_rig(toy, controller=slow, backend={"control_period": 0.04}) as (_ctl, be):
        be.reset("rest")
        start = time.perf_counter()
        be.advance()
        # 2 ticks of 0.08 s wall; the first comes 0..0.08 s after the command
        assert time.perf_counter() - start >= 0.08 * 0.9
    tight = {"control_period": 0.04, "cycle_timeout": 0.05}
    with sim_rig(ToyGripper(control_period=0.02), controller=slow, backend=tight) as (_, be):
        be.reset("rest")
        with pytest.raises(HardwareError, match=r"cycle timeout: command .* not in force"):
            be.advance()


def test_user_bus_is_not_shut_down_and_close_is_idempotent() -> None:
    channel = unique_channel()
    with (
        SimulatedController(ToyGripper(), interface="virtual", channel=channel),
        can.Bus(interface="virtual", channel=channel) as bus,
    ):
        be = CanBackend(bus=bus)
        be.reset()
        be.close()
        be.close()
        bus.send(
            can.Message(arbitration_id=FrameId.PC_HEARTBEAT, data=bytes(6), is_extended_id=False)
        )
        with pytest.raises(HardwareError, match="closed"):
            be.advance()


def test_unknown_settings_and_bad_limits_are_refused() -> None:
    with pytest.raises(TypeError, match="control_perod"):
        CanBackend("virtual", unique_channel(), control_perod=0.2)
    with pytest.raises(ValueError, match="encodable"):
        CanBackend("virtual", unique_channel(), actor_high=(4.0,) * N_ACTORS)
    with pytest.raises(ValueError, match="12 values"):
        CanBackend("virtual", unique_channel(), actor_low=(0.0,) * 3)
    with pytest.raises(ValueError, match="control_period"):
        CanBackend("virtual", unique_channel(), control_period=0.0)


def test_missing_unknown_and_uninstalled_interfaces_give_clear_errors() -> None:
    with pytest.raises(ValueError, match="needs interface= and channel="):
        CanBackend()
    with pytest.raises(ValueError, match="unknown python-can interface 'socketcam'"):
        CanBackend("socketcam", "can0")
    with pytest.raises(ValueError, match=">= 500 kbit/s"):
        CanBackend("virtual", unique_channel(), bitrate=250_000)
    with pytest.raises(HardwareError, match="pcan"):
        CanBackend("pcan", "PCAN_USBBUS1", connect_timeout=0.1)  # PCAN driver not installed here


def test_no_controller_on_the_bus() -> None:
    start = time.perf_counter()
    with pytest.raises(HardwareError, match=r"no ControllerHeartbeat .* within 0\.2 s"):
        CanBackend("virtual", unique_channel(), connect_timeout=0.2)
    assert time.perf_counter() - start < 2.0


def test_controller_of_another_protocol_version_is_refused() -> None:
    channel = unique_channel()
    with SimulatedController(ToyGripper(), interface="virtual", channel=channel, version=(3, 0)):
        with pytest.raises(HardwareError, match=r"protocol 3\.0, dexgrip speaks 2\.0"):
            CanBackend("virtual", channel)


def test_controller_clips_targets_outside_its_own_limits() -> None:
    channel = unique_channel()
    toy = ToyGripper()
    codec = Codec()
    with (
        SimulatedController(toy, interface="virtual", channel=channel) as ctl,
        can.Bus(interface="virtual", channel=channel) as pc,
    ):
        # the activation frame (FaultReset=1): a READY controller ignores plain POSITION
        pc.send(codec.finger_command(1, [0.0, 3.0, 0.0], counter=1, fault_reset=True))
        got = None
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            msg = pc.recv(timeout=0.1)
            if msg is not None and msg.arbitration_id == FrameId.FINGER_FEEDBACK_1:
                got = codec.decode(msg)
                if got.signals["CounterEcho"] == 1:
                    break
        assert got is not None and got.signals["Status"] & FingerStatus.TARGET_CLIPPED
        assert ctl._targets[1] == pytest.approx(toy.actor_high[1])
