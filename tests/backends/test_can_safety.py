"""The safety layer of the CAN backend: one test per point of issue 21 (1-6) and the PC-side
robustness cases of issue 25, each failing before its fix. Virtual bus, no sleeps."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import can
import numpy as np
import pytest
from can.interfaces.virtual import VirtualBus

from dexgrip.backends.base import HardwareError
from dexgrip.backends.can import CanBackend, SerialImu, SimulatedController
from dexgrip.backends.can.protocol import (
    FINGER_COMMAND_IDS,
    Codec,
    ControllerState,
    EStopAction,
    EStopReason,
    EStopSource,
    Fault,
    FingerStatus,
    FrameId,
    Mode,
    PcState,
)
from dexgrip.backends.can.safety import TRANSITIONS, Safety, SafetyMachine
from dexgrip.backends.can.testing import (
    BlockedGripper,
    EchoOnArrivalController,
    Switch,
    ThreadGuard,
    ToyGripper,
    sim_rig,
    toy_postures,
    unique_channel,
)
from dexgrip.constants import N_ACTORS

pytestmark = pytest.mark.timeout(30)
FAST = {"feedback_timeout": 0.2, "echo_timeout": 0.2, "cycle_timeout": 1.0}


@pytest.fixture(autouse=True)
def no_thread_left() -> Iterator[None]:
    with ThreadGuard():
        yield


class Spy(can.Listener):
    """Collects every frame on the bus (a third node)."""

    def __init__(self) -> None:
        self.frames: list[can.Message] = []
        self._lock = threading.Condition()

    def on_message_received(self, msg: can.Message) -> None:
        with self._lock:
            self.frames.append(msg)
            self._lock.notify_all()

    def ids(self, fid: int) -> list[can.Message]:
        with self._lock:
            return [m for m in self.frames if m.arbitration_id == fid]

    def wait_for(self, predicate: Callable[[Spy], bool], timeout: float = 5.0) -> bool:
        """Block until ``predicate(self)`` holds (its notifier thread may lag behind)."""
        with self._lock:
            return self._lock.wait_for(lambda: predicate(self), timeout=timeout)


# --- the state machine -----------------------------------------------------------------------
def test_safety_machine_refuses_transitions_outside_its_table() -> None:
    m = SafetyMachine()
    m.to(Safety.ACTIVE)
    m.to(Safety.ESTOP, "stop", EStopSource.OPERATOR)
    assert m.heartbeat_state == PcState.HOLD  # not the PC's own stop
    with pytest.raises(HardwareError, match="emergency stop latched"):
        m.to(Safety.ACTIVE)  # a stop is left only through release(), to CONFIGURED
    with pytest.raises(RuntimeError, match="HOLD -> HOLD|CLOSED -> ACTIVE"):
        closed = SafetyMachine()
        closed.to(Safety.CLOSED)
        closed.to(Safety.ACTIVE)
    m.to(Safety.ESTOP, "again", EStopSource.PC)
    assert m.reason == "stop" and m.stop_source == EStopSource.OPERATOR  # the first stays
    assert all(Safety.CLOSED in TRANSITIONS[s] for s in Safety if s is not Safety.CLOSED)
    assert TRANSITIONS[Safety.CLOSED] == frozenset()


# --- 1. controller faults --------------------------------------------------------------------
@pytest.mark.parametrize(
    ("fault", "name"),
    [
        (Fault.PRESSURE_LOW, "PRESSURE_LOW"),
        (Fault.IR_SENSOR, "IR_SENSOR"),
        (Fault.INTERNAL, "INTERNAL"),
    ],
)
def test_controller_fault_raises_names_it_and_leaves_the_gripper_holding(
    fault: Fault, name: str
) -> None:
    with sim_rig(backend=FAST) as (ctl, be):
        s = be.reset("grasp")
        be.advance()
        ctl.inject_fault(fault)
        assert ctl.wait_until(lambda c: c.state == ControllerState.FAULT)
        held = ctl._targets.copy()
        with pytest.raises(HardwareError, match=f"controller fault: {name}"):
            for _ in range(20):  # before the fix 20 cycles ran with no error
                be.command(s.actor_targets + 0.05)
                be.advance()
        state = be.read()
        assert state.faults & fault
        if fault == Fault.IR_SENSOR:
            assert math.isnan(state.ball_height)  # not a valid 0.0 m
        np.testing.assert_array_equal(ctl._targets, held)  # holding
        assert be.safety.state is Safety.HOLD
        with pytest.raises(HardwareError, match="holds after an earlier error.*" + name):
            be.advance()
        if fault != Fault.INTERNAL:
            ctl.inject_fault(fault, present=False)
            be.activate()  # FaultReset clears a fault whose cause is gone
            assert ctl.state == ControllerState.ACTIVE and not ctl.faults
        else:
            with pytest.raises(HardwareError, match="activation refused.*INTERNAL"):
                be.activate()


def test_encoder_fault_of_one_finger() -> None:
    with sim_rig(backend=FAST) as (ctl, be):
        be.reset("rest")
        ctl.set_encoder_fault(3)
        with pytest.raises(HardwareError, match="encoder fault on finger 3"):
            for _ in range(20):
                be.advance()
        assert be.read().finger_status[2] & FingerStatus.ENCODER_FAULT
        assert ctl.state == ControllerState.FAULT and ctl.faults & Fault.ENCODER


# --- 2. the PC's stop: confirmed, retried, reported --------------------------------------------
def test_pc_stop_is_confirmed_retried_and_in_the_heartbeat() -> None:
    rx = Switch()
    rx.drop, rx.drop_count = {FrameId.EMERGENCY_STOP}, 1  # the first stop frame is lost
    spy = Spy()
    with sim_rig(controller={"rx_filter": rx}) as (ctl, be):
        notifier = can.Notifier(
            can.Bus(interface="virtual", channel=ctl.bus.channel_info.split()[-1]), [spy]
        )
        try:
            be.reset("grasp")
            be.emergency_stop()  # returns only once the controller reports ESTOP
            assert ctl.state == ControllerState.ESTOP and ctl.estop_source == EStopSource.PC
            # the stop may be confirmed through the heartbeat before the controller thread has
            # taken the lost first frame in: wait for it, and for the spy's notifier thread
            assert rx.event.wait(timeout=5.0)

            def states(spy: Spy) -> list[float]:
                return [Codec().decode(m).signals["State"] for m in spy.ids(FrameId.PC_HEARTBEAT)]

            assert spy.wait_for(lambda sp: PcState.ESTOP in states(sp))
            hb = states(spy)
            assert hb[-1] == PcState.ESTOP  # not ACTIVE
            assert all(st == PcState.ESTOP for st in hb[hb.index(PcState.ESTOP) :])
        finally:
            notifier.stop()
            notifier.bus.shutdown()


def test_pc_stop_that_is_never_confirmed_is_an_error() -> None:
    rx = Switch()
    rx.drop = {FrameId.EMERGENCY_STOP, FrameId.PC_HEARTBEAT}  # every stop path lost
    with sim_rig(controller={"rx_filter": rx, "heartbeat_timeout": 30.0}) as (ctl, be):
        be.reset("grasp")
        start = time.monotonic()
        with pytest.raises(HardwareError, match="emergency stop not confirmed.*cut the power"):
            be.emergency_stop()
        assert time.monotonic() - start < 1.5
        assert ctl.state != ControllerState.ESTOP
        with pytest.raises(HardwareError, match="latched"):
            be.advance()  # the PC side stays stopped


# --- 3. release rules per source ---------------------------------------------------------------
def test_software_releases_only_its_own_stop() -> None:
    codec = Codec()
    with sim_rig() as (ctl, be):
        be.reset("grasp")
        ctl.trigger_emergency_stop()
        assert ctl.wait_until(lambda c: c.state == ControllerState.ESTOP)
        # a RESET frame from the PC does not release the operator's stop
        be._send(codec.emergency_stop(EStopAction.RESET, EStopSource.PC, EStopReason.NONE, 0))
        assert ctl.wait_until(lambda c: c.stats["release_refused"] == 1)
        assert ctl.state == ControllerState.ESTOP
        ctl.reset_local_stop()
        assert ctl.wait_until(lambda c: c.state == ControllerState.READY)
        be.reset_emergency_stop()
        # the PC's own stop: released by the PC, not by a local reset while the PC holds it
        be.reset("grasp")
        be.emergency_stop()
        ctl.reset_local_stop()
        assert ctl.wait_until(lambda c: c.stats["local_reset_refused"] == 1)
        assert ctl.state == ControllerState.ESTOP
        be.reset_emergency_stop()
        assert ctl.state == ControllerState.READY and not ctl.faults & Fault.EMERGENCY_STOP
        be.reset("rest")


# --- 4. the rate limit, the command rate, partial sets ------------------------------------------
def test_rate_limit_is_per_cycle_however_often_command_is_called() -> None:
    with sim_rig(backend={"max_step": 0.05}) as (ctl, be):
        s = be.reset("grasp")
        base = s.actor_targets.copy()
        for _ in range(4):  # before the fix: four calls moved 4 x max_step
            sent = be.command(base + 1.0)
        assert np.all(sent - base <= 0.05 + 1e-9)
        be.advance()
        assert np.all(np.abs(ctl._targets - base) <= 0.05 + 1e-4)
        sent2 = be.command(base + 1.0)  # the next cycle moves on by at most one step
        assert np.all(sent2 - sent <= 0.05 + 1e-9)


def test_activate_with_targets_is_rate_limited_from_the_measured_positions() -> None:
    with sim_rig(backend={"max_step": 0.1, "auto_activate": False}) as (ctl, be):
        s = be.reset("rest")
        far = np.minimum(s.actor_positions + 0.5, be.actor_high)
        be.activate(far)
        assert np.all(np.abs(ctl._targets - s.actor_positions) <= 0.1 + 1e-4)


def test_command_rate_is_capped() -> None:
    spy = Spy()
    with sim_rig(backend={"min_command_interval": 0.02}) as (ctl, be):
        bus = can.Bus(interface="virtual", channel=ctl.bus.channel_info.split()[-1])
        notifier = can.Notifier(bus, [spy])
        try:
            s = be.reset("grasp")
            activation = be._counter  # its frames may reach the spy's thread late
            start = time.monotonic()
            n = 0
            while time.monotonic() - start < 0.2:
                be.command(s.actor_targets + 0.001 * (n % 2))
                n += 1
            elapsed = time.monotonic() - start
            last = be._counter  # the newest set sent; frames of one sender keep their order

            def counters(sp: Spy) -> list[float]:
                return [Codec().decode(m).signals["Counter"] for m in sp.ids(FINGER_COMMAND_IDS[0])]

            assert spy.wait_for(lambda sp: last in counters(sp))
            sets = len([c for c in counters(spy) if c != activation])
            assert n > 50  # far more calls than sets
            assert sets <= elapsed / 0.02 + 2
            assert be.stats["deferred_sets"] >= n - sets - 2
            be.advance()  # the newest targets go out
        finally:
            notifier.stop()
            bus.shutdown()


class FailOnNthCommand(VirtualBus):
    """A virtual bus whose ``fail_at``-th FingerCommand frame from now fails to send."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.fail_at: int | None = None

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.fail_at is not None and msg.arbitration_id in FINGER_COMMAND_IDS:
            self.fail_at -= 1
            if self.fail_at == 0:
                self.fail_at = None
                raise can.CanOperationError("transmit buffer full (simulated)")
        super().send(msg, timeout)


def test_send_error_in_the_middle_of_a_set_latches_a_hold() -> None:
    channel = unique_channel()
    with SimulatedController(ToyGripper(), interface="virtual", channel=channel) as ctl:
        bus = FailOnNthCommand(channel=channel)
        try:
            with CanBackend(bus=bus, min_command_interval=0.0, **FAST) as be:
                s = be.reset("grasp")
                bus.fail_at = 2  # finger 1 gets the set, finger 2's frame fails
                with pytest.raises(HardwareError, match="incomplete: fingers 1-1 got it"):
                    be.command(s.actor_targets + 0.05)
                assert be.safety.state is Safety.HOLD
                with pytest.raises(HardwareError, match="holds after an earlier error"):
                    be.advance()  # before the fix the next advance() went on
                assert ctl.wait_until(lambda c: c.state == ControllerState.READY)  # Mode=HOLD
        finally:
            bus.shutdown()


# --- 5. reboots and version changes -----------------------------------------------------------
def _reboot_and_drive(
    ctl: Any, be: Any, refusal: str, before_reboot: Callable[[], None] | None = None
) -> None:
    """Drive the grasp, reboot the controller (``before_reboot()`` first) and check that the
    backend refuses to drive on (``refusal``) and never drives it without re-activation."""
    s = be.reset("grasp")
    be.advance()
    boot = ctl.boot_id
    if before_reboot is not None:
        before_reboot()
    ctl.reboot()
    assert ctl.wait_until(lambda c: c.boot_id != boot and c.state == ControllerState.READY)
    with pytest.raises(HardwareError, match=refusal):
        for _ in range(20):
            be.command(s.actor_targets)
            be.advance()
    assert ctl.state != ControllerState.ACTIVE  # never driven on without re-activation


def test_controller_reboot_while_active_forces_reactivation() -> None:
    with sim_rig(backend=FAST) as (ctl, be):
        _reboot_and_drive(ctl, be, "controller (rebooted|left ACTIVE)")
        be.reset("grasp")
        assert ctl.state == ControllerState.ACTIVE
        be.advance()


def test_a_rebooted_controller_sends_its_new_boot_id_first() -> None:
    sent: list[tuple[int, can.Message]] = []

    def record(msg: can.Message) -> tuple[can.Message]:
        sent.append((ctl.stats["reboots"], msg))  # the controller thread: reboots done so far
        return (msg,)

    ctl = SimulatedController(
        ToyGripper(), interface="virtual", channel=unique_channel(), tx_filter=record
    )
    with ctl:
        boot = ctl.boot_id
        assert ctl.wait_until(lambda c: c.stats["refresh_bursts"] >= 2)  # feedback flowing
        ctl.reboot()
        assert ctl.wait_until(lambda c: c.stats["refresh_bursts"] >= 4 and c.boot_id != boot)
    first = next(m for n, m in sent if n == 1)  # frames of one node arrive in this order
    assert first.arbitration_id == FrameId.CONTROLLER_HEARTBEAT
    assert Codec().decode(first).signals["BootId"] == ctl.boot_id != boot


def test_a_reboot_whose_heartbeats_are_lost_is_adopted_by_the_next_reset() -> None:
    """The status shows the restart first (echo 0 or READY): the error waits for a heartbeat to
    name it, and reset() adopts the new boot id before it re-activates (before: the heartbeat
    came after the re-activation and the next advance() failed)."""
    tx = Switch()
    settings = {**FAST, "connect_timeout": 1.0}  # the longest wait for a heartbeat
    with sim_rig(controller={"tx_filter": tx}, backend=settings) as (ctl, be):
        lose_heartbeats = {FrameId.CONTROLLER_HEARTBEAT}  # every one lost until the reset
        _reboot_and_drive(
            ctl, be, "controller left ACTIVE", lambda: setattr(tx, "drop", lose_heartbeats)
        )
        tx.drop = set()
        be.reset("grasp")
        assert be.stats["controller_changes"] == 1 and ctl.state == ControllerState.ACTIVE
        be.advance()


def test_controller_restarted_with_another_protocol_version_is_refused() -> None:
    with sim_rig(backend=FAST) as (ctl, be):
        be.reset("grasp")
        ctl.reboot(version=(3, 0))
        with pytest.raises(HardwareError, match=r"(restarted as CAN protocol 3\.0|left ACTIVE)"):
            for _ in range(20):
                be.advance()
        with pytest.raises(HardwareError, match=r"(speaks|restarted as) CAN protocol 3\.0"):
            be.reset("grasp")  # or, if its heartbeat comes late, the activation or first cycle
            be.advance()
        with pytest.raises(HardwareError, match=r"speaks CAN protocol 3\.0"):
            be.reset("grasp")  # refused for good


def test_ready_controller_ignores_position_without_activation() -> None:
    codec = Codec()
    with sim_rig() as (ctl, be):
        be.reset("rest")
        be.deactivate()
        assert ctl.wait_until(lambda c: c.state == ControllerState.READY)
        held = ctl._targets.copy()
        be._send(codec.finger_command(1, held[:3] + 0.05, counter=77, mode=Mode.POSITION))
        assert ctl.wait_until(lambda c: c.stats["position_ignored_not_active"] >= 1)
        assert ctl.state == ControllerState.READY
        np.testing.assert_array_equal(ctl._targets, held)


# --- 6. smaller ones -------------------------------------------------------------------------
@pytest.mark.parametrize(
    "name", ["feedback_timeout", "echo_timeout", "reset_timeout", "cycle_timeout"]
)
def test_nan_timeouts_are_refused(name: str) -> None:
    with pytest.raises(ValueError, match=f"{name} must be a finite number of seconds > 0, got nan"):
        CanBackend("virtual", unique_channel(), **{name: math.nan})


@pytest.mark.parametrize("timeout", [math.nan, 0.0, -1.0, math.inf])
def test_a_stop_release_refuses_a_timeout_that_never_ends(timeout: float) -> None:
    with sim_rig(backend=FAST) as (_, be):
        with pytest.raises(ValueError, match="timeout must be a finite number of seconds > 0"):
            be.reset_emergency_stop(timeout=timeout)


def test_a_latched_stop_is_left_only_through_its_release() -> None:
    machine = SafetyMachine()
    machine.to(Safety.ACTIVE)
    machine.to(Safety.ESTOP, "operator", EStopSource.OPERATOR)
    for new in (Safety.CONFIGURED, Safety.ACTIVE, Safety.HOLD):
        with pytest.raises(HardwareError, match="emergency stop latched"):
            machine.to(new)  # the race of issue 21: a check, then a stop, then this call
    assert machine.hold("an error") is None and machine.state is Safety.ESTOP
    assert machine.stop_source is EStopSource.OPERATOR
    machine.release()
    assert machine.state is Safety.CONFIGURED and machine.stop_source is EStopSource.NONE


def test_lost_feedback_frames_are_named_as_feedback() -> None:
    tx = Switch()
    with sim_rig(controller={"tx_filter": tx}, backend=FAST) as (_, be):
        be.reset("grasp")
        tx.drop = {FrameId.FINGER_FEEDBACK_2}
        with pytest.raises(
            HardwareError, match="FingerFeedback2 frame.*feedback frames of finger 2"
        ):
            be.advance()


def test_missing_serial_imu_port_is_a_one_line_error() -> None:
    imu = SerialImu("/dev/dexgrip-missing-port")
    with pytest.raises(
        HardwareError, match="cannot open the IMU serial port '/dev/dexgrip-missing-port'"
    ) as info:
        imu.start()
    assert "\n" not in str(info.value)


def test_close_stops_the_serial_imu_it_started() -> None:
    imu = SerialImu("loop://", read_timeout=0.01)
    with sim_rig(backend={"imu": imu, "require_imu": False}) as (_, be):
        be.read()
        assert imu._thread is not None and imu._thread.is_alive()
    assert imu._thread is None and imu._stream is None  # thread joined, port closed


def test_ctrl_c_inside_advance_leaves_the_backend_holding() -> None:
    armed = threading.Event()

    def clock() -> float:
        if armed.is_set() and threading.current_thread() is threading.main_thread():
            armed.clear()
            raise KeyboardInterrupt
        return time.monotonic()

    with sim_rig(backend={"clock": clock}) as (ctl, be):
        be.reset("grasp")
        armed.set()
        with pytest.raises(KeyboardInterrupt):
            be.advance()
        assert be.safety.state is Safety.HOLD and "KeyboardInterrupt" in (be.safety.reason or "")
        assert ctl.wait_until(lambda c: c.state == ControllerState.READY)  # Mode=HOLD arrived


def test_close_sends_stopping() -> None:
    spy = Spy()
    with sim_rig() as (ctl, be):
        bus = can.Bus(interface="virtual", channel=ctl.bus.channel_info.split()[-1])
        notifier = can.Notifier(bus, [spy])
        try:
            be.reset("rest")
            be.close()

            def states(sp: Spy) -> list[float]:
                return [Codec().decode(m).signals["State"] for m in sp.ids(FrameId.PC_HEARTBEAT)]

            spy.wait_for(lambda sp: PcState.STOPPING in states(sp))  # the notifier thread lags
            assert states(spy)[-1] == PcState.STOPPING
        finally:
            notifier.stop()
            bus.shutdown()


# --- issue 25: the PC side is robust to any reading of the contract ----------------------------
def test_boot_echo_zero_with_lost_frames_does_not_acknowledge_activation() -> None:
    rx = Switch()
    rx.drop = {FrameId.FINGER_COMMAND_2}  # every frame of finger 2 is lost
    with sim_rig(controller={"rx_filter": rx}, backend=FAST) as (_, be):
        with pytest.raises(
            HardwareError, match="did not acknowledge activation.*fingers not echoing it: \\[2\\]"
        ):
            be.activate()  # before: the PC's first counter was 0, as the boot echo


def test_reset_echoed_on_arrival_still_ends_in_the_posture() -> None:
    channel = unique_channel()
    with EchoOnArrivalController(ToyGripper(), interface="virtual", channel=channel):
        with CanBackend("virtual", channel) as be:
            be.reset("rest")
            state = be.reset("grasp")
            np.testing.assert_allclose(state.actor_positions, toy_postures()["grasp"], atol=1e-3)
            assert be.stats["reset_settle_bursts"] >= 1  # it waited past the early echo


def test_reset_blocked_short_of_the_posture_is_an_error_naming_the_actor() -> None:
    with sim_rig(BlockedGripper(short=0.36), backend={"reset_timeout": 0.5}) as (_, be):
        with pytest.raises(HardwareError, match="finger2_swing is 0.360 rad from the posture"):
            be.reset("grasp")
        assert not be.active


def test_slow_boot_ignoring_frames_ends_in_a_working_gripper() -> None:
    with sim_rig(controller={"boot_time": 1.5}) as (ctl, be):
        assert ctl.state == ControllerState.BOOT
        state = be.reset("grasp")  # waits BOOT out instead of failing after the reset timeout
        np.testing.assert_allclose(state.actor_positions, toy_postures()["grasp"], atol=1e-3)
        assert be.stats["boot_waits"] == 1 and ctl.stats["resets"] == 1
        be.advance()


def test_targets_stay_in_limits_on_the_wire() -> None:
    spy = Spy()
    with sim_rig() as (ctl, be):
        bus = can.Bus(interface="virtual", channel=ctl.bus.channel_info.split()[-1])
        notifier = can.Notifier(bus, [spy])
        try:
            be.reset("grasp")
            for sign in (1, -1, 1):
                be.command(np.full(N_ACTORS, sign * 1e3))
                be.advance()
        finally:
            notifier.stop()
            bus.shutdown()
        codec = Codec()
        for f, fid in enumerate(FINGER_COMMAND_IDS):
            for m in spy.ids(fid):
                sig = codec.decode(m).signals
                t = np.array([sig["Target1"], sig["Target2"], sig["Target3"]])
                assert np.all(t >= be.actor_low[3 * f : 3 * f + 3] - 1e-4)
                assert np.all(t <= be.actor_high[3 * f : 3 * f + 3] + 1e-4)
