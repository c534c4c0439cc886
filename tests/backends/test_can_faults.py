"""Faults on a virtual bus, each with its documented outcome (see docs/can_protocol.md).

Outcomes are either *recovery* (the cycle completes, a counter in ``stats`` says what happened)
or a :class:`HardwareError` naming the fault, after which the backend holds (Mode=HOLD sent,
commands refused until ``activate()`` / ``reset()``). Every wait is bounded; no test sleeps; no
thread is left behind.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable, Iterator
from typing import Any

import can
import numpy as np
import pytest
from can.interfaces.virtual import VirtualBus

from dexgrip.backends.base import HardwareError
from dexgrip.backends.can import CanBackend, FakeImu, SimulatedController
from dexgrip.backends.can.protocol import (
    FINGER_FEEDBACK_IDS,
    IMU_IDS,
    Codec,
    ControllerState,
    Fault,
    FrameId,
)
from dexgrip.backends.can.testing import Switch, ThreadGuard, ToyGripper, sim_rig, unique_channel
from dexgrip.constants import N_ACTORS

pytestmark = pytest.mark.timeout(30)
FAST = {"feedback_timeout": 0.15, "echo_timeout": 0.15, "cycle_timeout": 1.0}


@pytest.fixture(autouse=True)
def no_thread_left() -> Iterator[None]:
    with ThreadGuard():
        yield


def episode(be: CanBackend, n: int = 5) -> np.ndarray:
    """Reset and run ``n`` cycles of a fixed command sequence; the readings as rows."""
    s = be.reset("grasp", seed=2)
    rows = []
    for i in range(n):
        be.command(s.actor_targets + 0.04 * np.sin(i + np.arange(N_ACTORS)))
        s = be.advance()
        rows.append(np.concatenate([s.actor_positions, [s.ball_height], s.ball_euler]))
    return np.array(rows)


@pytest.fixture(scope="module")
def clean_run() -> np.ndarray:
    with sim_rig() as (_, be):
        return episode(be)


# --- dropped ---------------------------------------------------------------------------------
def test_dropped_feedback_frame_recovers_with_the_next_burst(clean_run: np.ndarray) -> None:
    sw = Switch()
    sw.drop, sw.drop_count = {FrameId.FINGER_FEEDBACK_2}, 3
    with sim_rig(controller={"tx_filter": sw}) as (ctl, be):
        rows = episode(be)
        assert sw.event.is_set() and ctl.stats["refresh_bursts"] > 0
    np.testing.assert_allclose(rows, clean_run)  # same physics, later burst


def test_dropped_command_frame_is_retransmitted(clean_run: np.ndarray) -> None:
    sw = Switch()
    with sim_rig(controller={"rx_filter": sw}) as (ctl, be):
        be.reset("grasp")
        sw.drop, sw.drop_count = {FrameId.FINGER_COMMAND_3}, 1
        sent = be.command(be.read().actor_targets + 0.05)
        be.advance()
        assert sw.event.is_set()
        assert be.stats["retransmits"] == 1
        np.testing.assert_allclose(ctl._targets, sent, atol=1e-4)  # arrived after all


def test_command_frames_always_lost_raise_and_hold() -> None:
    sw = Switch()
    with sim_rig(controller={"rx_filter": sw}, backend=FAST) as (ctl, be):
        be.reset("grasp")
        sw.drop = {FrameId.FINGER_COMMAND_3}
        be.command(be.read().actor_targets)
        with pytest.raises(HardwareError, match="finger 3 does not echo command counter"):
            be.advance()
        with pytest.raises(HardwareError, match="holds after an earlier error"):
            be.advance()
        assert ctl.wait_until(lambda c: c.state == ControllerState.READY)  # Mode=HOLD arrived
        sw.drop = set()
        be.activate()  # explicit recovery
        be.advance()


# --- delayed ---------------------------------------------------------------------------------
class DelayStatus:
    """Holds every ControllerStatus frame back until the next one (a one-burst delay)."""

    def __init__(self) -> None:
        self.held: can.Message | None = None
        self.forever = False

    def __call__(self, msg: can.Message) -> Iterable[can.Message]:
        if msg.arbitration_id != FrameId.CONTROLLER_STATUS:
            return (msg,)
        if self.forever:
            return ()
        out, self.held = self.held, msg
        return () if out is None else (out,)


def test_delayed_status_recovers(clean_run: np.ndarray) -> None:
    with sim_rig(controller={"tx_filter": DelayStatus()}) as (_, be):
        np.testing.assert_allclose(episode(be), clean_run)


def test_status_delayed_past_the_timeout_is_stale_feedback() -> None:
    delay = DelayStatus()
    with sim_rig(controller={"tx_filter": delay}, backend=FAST) as (_, be):
        be.reset("rest")
        delay.forever = True
        start = time.monotonic()
        with pytest.raises(HardwareError, match="feedback stale: no ControllerStatus frame"):
            be.advance()
        assert time.monotonic() - start < 1.0


# --- duplicated / reordered ------------------------------------------------------------------
def test_duplicated_frames_change_nothing(clean_run: np.ndarray) -> None:
    tx, rx = Switch(), Switch()
    tx.duplicate = {int(f) for f in FrameId}
    rx.duplicate = {int(f) for f in FrameId}
    with sim_rig(controller={"tx_filter": tx, "rx_filter": rx}) as (ctl, be):
        rows = episode(be)
        assert ctl.stats["resets"] == 1  # a duplicated ResetRequest is a repeat: done once
        assert ctl.stats["reset_repeated"] >= 1
    np.testing.assert_allclose(rows, clean_run)


class ReverseBurst:
    """Sends every feedback burst in reverse order (status first, then IMU, then fingers)."""

    def __init__(self) -> None:
        self.buffer: list[can.Message] = []

    def __call__(self, msg: can.Message) -> Iterable[can.Message]:
        burst_ids = {*FINGER_FEEDBACK_IDS, *IMU_IDS, FrameId.CONTROLLER_STATUS}
        if msg.arbitration_id not in burst_ids:
            return (msg,)
        self.buffer.append(msg)
        if msg.arbitration_id != FrameId.CONTROLLER_STATUS:
            return ()
        out, self.buffer = self.buffer[::-1], []
        return out


def test_reordered_burst_recovers(clean_run: np.ndarray) -> None:
    with sim_rig(controller={"tx_filter": ReverseBurst()}) as (_, be):
        np.testing.assert_allclose(episode(be), clean_run, atol=1e-4)


def test_stale_echo_from_an_old_frame_is_not_taken_as_new() -> None:
    """A finger frame of the previous counter arriving late does not complete the cycle."""
    codec = Codec()
    channel = unique_channel()
    with (
        sim_rig(channel=channel) as (_, be),
        can.Bus(interface="virtual", channel=channel) as rogue,
    ):
        s = be.reset("grasp")
        old = be._counter
        rogue.send(codec.finger_feedback(1, [9, 9, 9], echo=old, status=0))
        s = be.advance()
        assert np.all(np.abs(s.actor_positions) < 3.0)  # the rogue values were replaced


# --- malformed -------------------------------------------------------------------------------
def test_malformed_and_unknown_frames_are_counted_and_ignored() -> None:
    channel = unique_channel()
    with (
        sim_rig(channel=channel) as (ctl, be),
        can.Bus(interface="virtual", channel=channel) as rogue,
    ):
        be.reset("rest")
        junk = [
            can.Message(arbitration_id=0x181, data=b"\x01\x02\x03", is_extended_id=False),
            can.Message(arbitration_id=0x189, data=bytes(7), is_extended_id=False),
            can.Message(arbitration_id=0x201, data=bytes(2), is_extended_id=False),  # to ctl
            can.Message(arbitration_id=0x555, data=bytes(8), is_extended_id=False),
            can.Message(arbitration_id=0x181, data=bytes(8), is_extended_id=True),
            can.Message(arbitration_id=0x185, is_remote_frame=True, dlc=8, is_extended_id=False),
        ]
        for msg in junk:
            rogue.send(msg)
        be.advance()  # frames sent before the command are handled before its feedback
        assert be.stats["malformed"] == 3
        assert be.stats["unknown"] == 3
        assert ctl.wait_until(lambda c: c.stats["malformed"] == 3 and c.stats["unknown"] == 3)
        be.advance()  # and nothing broke


def test_truncated_status_frames_end_in_stale_feedback() -> None:
    def truncate(msg: can.Message) -> can.Message:
        if msg.arbitration_id == FrameId.CONTROLLER_STATUS:
            return can.Message(
                arbitration_id=msg.arbitration_id, data=bytes(msg.data)[:6], is_extended_id=False
            )
        return msg

    sw = Switch()
    with sim_rig(controller={"tx_filter": sw}, backend=FAST) as (_, be):
        be.reset("rest")
        sw.corrupt = truncate
        with pytest.raises(HardwareError, match="feedback stale"):
            be.advance()
        assert be.stats["malformed"] >= 1


# --- silent controller / counter ----------------------------------------------------------------
def test_silent_controller_mid_episode() -> None:
    sw = Switch()
    with sim_rig(controller={"tx_filter": sw}, backend={**FAST, "echo_timeout": 0.5}) as (_, be):
        be.reset("grasp")
        be.advance()
        sw.silent = True
        with pytest.raises(HardwareError, match="feedback stale.*is the controller running"):
            be.advance()
        with pytest.raises(HardwareError, match="holds after an earlier error"):
            be.command(np.zeros(N_ACTORS))
        sw.silent = False
        be.reset("grasp")  # controller back: reset recovers
        be.advance()


def test_controller_that_stops_echoing_the_counter() -> None:
    codec = Codec()

    def freeze_echo(msg: can.Message) -> can.Message:
        if msg.arbitration_id != FrameId.CONTROLLER_STATUS:
            return msg
        d = codec.decode(msg).signals
        d["CounterEcho"] = 77
        return codec.encode(FrameId.CONTROLLER_STATUS, d)

    sw = Switch()
    with sim_rig(controller={"tx_filter": sw}, backend=FAST) as (_, be):
        be.reset("rest")
        sw.corrupt = freeze_echo
        with pytest.raises(HardwareError, match="stopped echoing the command counter: sent"):
            be.advance()


# --- bus errors ------------------------------------------------------------------------------
class FlakyBus(VirtualBus):
    """A virtual bus whose send or receive fails on demand."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.fail_send = False
        self.fail_recv = threading.Event()

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.fail_send:
            raise can.CanOperationError("bus-off (simulated)")
        super().send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.fail_recv.is_set():
            self.fail_recv.clear()  # fail once
            raise can.CanOperationError("controller error passive (simulated)")
        return super()._recv_internal(timeout)


def test_bus_error_on_send() -> None:
    channel = unique_channel()
    with SimulatedController(ToyGripper(), interface="virtual", channel=channel):
        bus = FlakyBus(channel=channel)
        try:
            with CanBackend(bus=bus, **FAST) as be:
                be.reset("rest")
                bus.fail_send = True
                with pytest.raises(HardwareError, match="bus error sending 0x201.*bus-off"):
                    be.command(be.read().actor_targets)
                    be.advance()  # the set goes out here if command() deferred it
                with pytest.raises(HardwareError, match="holds after an earlier error"):
                    be.advance()
                bus.fail_send = False
                be.reset("rest")
                be.advance()
        finally:
            bus.shutdown()


def test_bus_error_in_the_receive_thread() -> None:
    channel = unique_channel()
    with SimulatedController(ToyGripper(), interface="virtual", channel=channel):
        bus = FlakyBus(channel=channel)
        try:
            with CanBackend(bus=bus, **FAST) as be:
                be.reset("rest")
                bus.fail_recv.set()
                with pytest.raises(HardwareError, match="receive thread.*error passive"):
                    for _ in range(100):  # fails within a cycle or two
                        be.advance()
                assert be.stats["rx_errors"] == 1
        finally:
            bus.shutdown()


# --- IMU -------------------------------------------------------------------------------------
def test_stale_fake_imu_raises_then_fresh_samples_recover() -> None:
    imu = FakeImu()
    channel = unique_channel()
    with SimulatedController(ToyGripper(), interface="virtual", channel=channel):
        with CanBackend("virtual", channel, imu=imu, imu_timeout=0.5) as be:
            imu.push(euler=[0.0, 0.0, 0.3], time_s=time.monotonic() - 10.0)
            with pytest.raises(HardwareError, match=r"IMU stale: last sample 10\.\d+ s old"):
                be.reset("rest")
            imu.push(euler=[0.0, 0.0, 0.3])
            s = be.activate()
            np.testing.assert_allclose(s.ball_euler, [0.0, 0.0, 0.3])
            assert s.imu_time == imu.latest().time


def test_no_imu_sample_at_all() -> None:
    with sim_rig(backend={"imu": FakeImu()}) as (_, be):
        with pytest.raises(HardwareError, match="IMU stale: no sample yet"):
            be.reset("rest")


def test_bus_imu_that_stops_goes_stale() -> None:
    sw = Switch()
    with sim_rig(controller={"tx_filter": sw}, backend={"imu_timeout": 0.05}) as (_, be):
        be.reset("rest")
        sw.drop = set(IMU_IDS)
        deadline = time.monotonic() + 3.0
        with pytest.raises(HardwareError, match="IMU stale"):
            while time.monotonic() < deadline:
                be.advance()


def test_missing_imu_tolerated_when_not_required() -> None:
    sw = Switch()
    sw.drop = set(IMU_IDS)
    with sim_rig(controller={"tx_filter": sw}, backend={"require_imu": False}) as (_, be):
        s = be.reset("rest")
        assert np.isnan(s.ball_quat).all() and np.isfinite(s.actor_positions).all()


# --- emergency stop --------------------------------------------------------------------------
def test_operator_emergency_stop_mid_episode_latches_until_explicit_reset() -> None:
    with sim_rig() as (ctl, be):
        s = be.reset("grasp")
        be.advance()
        ctl.trigger_emergency_stop()
        assert ctl.wait_until(lambda c: c.state == ControllerState.ESTOP)
        with pytest.raises(HardwareError, match="emergency stop from the operator.*latched"):
            for _ in range(50):  # the EmergencyStop frame reaches the PC within a cycle
                be.command(s.actor_targets)
                be.advance()
        assert be.emergency_stopped
        with pytest.raises(HardwareError, match="reset_emergency_stop"):
            be.reset("grasp")  # a reset does not clear it
        assert ctl.state == ControllerState.ESTOP
        # software may not release the operator's stop (ISO 13850): only the local reset does
        with pytest.raises(HardwareError, match="operator can only be released at the gripper"):
            be.reset_emergency_stop()
        assert ctl.state == ControllerState.ESTOP and ctl.stats["release_refused"] == 0
        ctl.reset_local_stop()
        assert ctl.wait_until(lambda c: c.state == ControllerState.READY)
        with pytest.raises(HardwareError, match="reset_emergency_stop"):
            be.reset("grasp")  # the PC's latch stays until acknowledged
        be.reset_emergency_stop()
        assert ctl.state == ControllerState.READY and not be.emergency_stopped
        be.reset("grasp")
        be.advance()


def test_pc_emergency_stop() -> None:
    with sim_rig() as (ctl, be):
        be.reset("grasp")
        be.emergency_stop()
        assert ctl.wait_until(lambda c: c.state == ControllerState.ESTOP)
        assert ctl.faults & Fault.EMERGENCY_STOP
        with pytest.raises(HardwareError, match="emergency stop by the PC"):
            be.advance()
        be.reset_emergency_stop()
        be.reset("rest")


# --- controller watchdog ---------------------------------------------------------------------
def test_controller_watchdog_holds_when_commands_stop() -> None:
    with sim_rig(controller={"command_timeout": 0.05}) as (ctl, be):
        s = be.reset("grasp")
        targets = ctl._targets.copy()
        assert ctl.wait_until(lambda c: c.state == ControllerState.HOLD)
        assert ctl.faults & Fault.COMMAND_WATCHDOG
        np.testing.assert_array_equal(ctl._targets, targets)  # holds the last targets
        with pytest.raises(HardwareError, match="controller is in HOLD.*COMMAND_WATCHDOG"):
            be.command(s.actor_targets + 0.1)
            be.advance()
        np.testing.assert_array_equal(ctl._targets, targets)  # new targets ignored in HOLD
        be.activate()  # FaultReset clears the hold
        assert ctl.state == ControllerState.ACTIVE and not ctl.faults


def test_controller_watchdog_on_missing_pc_heartbeat() -> None:
    quiet_pc = {"heartbeat_period": 30.0}  # one heartbeat at start-up, then the PC "hangs"
    with sim_rig(controller={"heartbeat_timeout": 0.3}, backend=quiet_pc) as (ctl, be):
        be.reset("grasp")
        assert ctl.wait_until(lambda c: c.state == ControllerState.HOLD)
        assert ctl.faults & Fault.HEARTBEAT_WATCHDOG
        with pytest.raises(HardwareError, match="HOLD.*HEARTBEAT_WATCHDOG"):
            be.advance()


# --- bad commands ----------------------------------------------------------------------------
def test_nan_and_out_of_range_commands() -> None:
    with sim_rig() as (ctl, be):
        s = be.reset("grasp")
        with pytest.raises(ValueError, match="NaN or inf"):
            be.command(np.full(N_ACTORS, np.nan))
        sent = be.command(np.full(N_ACTORS, 1e9))  # clipped, rate limited, never wraps
        assert np.all(sent <= be.actor_high) and np.all(sent >= s.actor_targets)
        be.advance()
        np.testing.assert_allclose(ctl._targets, sent, atol=1e-4)


def test_emergency_stop_frame_lost_is_still_seen_in_the_status() -> None:
    sw = Switch()
    sw.drop = {FrameId.EMERGENCY_STOP}
    with sim_rig(controller={"tx_filter": sw}) as (ctl, be):
        be.reset("grasp")
        ctl.trigger_emergency_stop()
        assert ctl.wait_until(lambda c: c.state == ControllerState.ESTOP)
        start = time.monotonic()
        with pytest.raises(HardwareError, match="ESTOP|emergency stop"):
            be.advance()
        with pytest.raises(HardwareError, match="emergency stop"):
            be.reset("grasp")
        assert time.monotonic() - start < 1.0  # no waiting for the reset timeout
        ctl.reset_local_stop()
        assert ctl.wait_until(lambda c: c.state == ControllerState.READY)
        be.reset_emergency_stop()
        be.reset("grasp")
