"""The real dynamixel_sdk against the emulated Protocol 2.0 chain on a pseudo-terminal."""

from __future__ import annotations

import time

import pytest
from hw_helpers import later, once_then, smooth_move

from hw.drivers.base import ConnectTimeout, DriverError
from hw.drivers.dynamixel import DynamixelDriver, joints_for_model
from hw.emulators.dynamixel_chain import BUS_WATCHDOG, DynamixelChain, EmulatedServo
from hw.monitor import RunMonitor
from hw.play import play
from hw.safety import SafetyEnvelope

pytestmark = pytest.mark.hw
BAUD = 1_000_000


@pytest.fixture
def chain(omx):
    c = DynamixelChain(omx.servo_ids, baudrate=BAUD).start()
    try:
        yield c
    finally:
        c.close()


def _driver(chain, model, **kw):
    # A 0.5 s bus watchdog unless a test sets its own: with the driver's 0.1 s a host
    # loop stalled for 100 ms by a loaded test machine trips it, and the adapter-unplug
    # test once stopped on that "hardware_fault" instead of the driver error it checks.
    kw.setdefault("watchdog_s", 0.5)
    d = DynamixelDriver.for_model(chain.port, model, baudrate=BAUD, **kw)
    d.connect(1.0)
    return d


def _play(driver, model, duration_s=2.0):
    traj = smooth_move(model, [0.4, 0.25, -0.25, 0.2], duration_s=duration_s)
    return play(
        traj, driver, RunMonitor(joint_names=model.joint_names), SafetyEnvelope.from_model(model)
    )


def test_plays_to_completion_with_small_tracking_error(chain, omx):
    d = _driver(chain, omx)
    try:
        report = _play(d, omx)
    finally:
        d.close()
    assert report.completed, report.stop_reason
    assert report.samples_sent == report.samples_planned
    assert report.tracking_max_rad.max() < 0.02
    final = [chain.position_ticks(i) for i in omx.servo_ids]
    expected = [
        j.to_ticks(v)
        for j, v in zip(joints_for_model(omx), omx.home + [0.4, 0.25, -0.25, 0.2], strict=True)
    ]
    assert max(abs(a - b) for a, b in zip(final, expected, strict=True)) <= 2


@pytest.mark.parametrize(
    ("fault", "kind"),
    [
        ("overload", "hardware_fault"),
        ("no_reply", "driver_error"),
        ("corrupt", "driver_error"),
        ("unplugged", "driver_error"),
    ],
)
def test_injected_servo_fault_stops_within_bounded_time(chain, omx, fault, kind):
    d = _driver(chain, omx)
    try:
        # Inject once goal positions stream, not during the driver's setup writes.
        trigger = once_then(
            lambda: chain.goal_writes_after(0.0) > 0, 0.3, lambda: chain.inject(13, fault)
        )
        report = _play(d, omx)
        time.sleep(0.2)  # let the emulator drain the pty
        after_trip = chain.goal_writes_after(report.stop_reason.host_time_s)
        settled = chain.goal_writes_after(0.0)
        time.sleep(0.3)
        assert chain.goal_writes_after(0.0) == settled  # nothing more after the stop
    finally:
        d.close()
    assert not report.completed
    assert report.stop_reason.kind == kind
    assert "13" in report.stop_reason.detail or kind == "driver_error"
    assert report.stop_reason.host_time_s - trigger.fired_at < 0.2
    assert report.stop_latency_s < 0.5
    assert report.samples_sent < report.samples_planned
    # At most the stop's own hold command (goal = present position) reached the servos.
    assert after_trip <= len(omx.servo_ids)


def test_adapter_unplugged_mid_run(chain, omx):
    d = _driver(chain, omx)
    try:
        trigger = later(0.5, chain.unplug_adapter)
        report = _play(d, omx)
    finally:
        d.close()
    assert report.stop_reason.kind == "driver_error"
    assert report.stop_reason.host_time_s - trigger.fired_at < 0.2
    assert report.stop is not None and not report.stop.confirmed


def test_mismatched_baud_rate_fails_connect_quickly(chain, omx):
    chain.set_servo_baud(57600)
    t0 = time.monotonic()
    with pytest.raises(ConnectTimeout, match="did not answer a ping"):
        _driver(chain, omx)
    assert time.monotonic() - t0 < 2.0


def test_bus_watchdog_stops_servos_when_the_host_goes_quiet(chain, omx):
    d = _driver(chain, omx, watchdog_s=0.1)
    try:
        d.send_joint_target(omx.home + [1.0, 0.0, 0.0, 0.0])  # a far goal: the servo is moving
        time.sleep(0.3)  # host silent for longer than the watchdog
        moved = chain.position_ticks(11)
        time.sleep(0.2)
        assert chain.position_ticks(11) == moved
        assert chain.servos[11].table[BUS_WATCHDOG] == 0xFF
        state = d.read_state()
        assert any("bus watchdog expired" in f for f in state.faults)
    finally:
        d.close()


def test_the_emulated_watchdog_waits_while_host_bytes_are_unread():
    # The emulator's thread can be late (a loaded machine): bytes the host sent meanwhile
    # mean the bus was not quiet, as a real servo, reading them as they come, would know.
    late = EmulatedServo(1, last_contact=10.0)
    late.table[BUS_WATCHDOG] = 5  # 100 ms
    late.advance(0.002, 10.3, bus_pending=True)
    assert not late.watchdog_tripped
    late.advance(0.002, 10.3)
    assert late.watchdog_tripped and late.table[BUS_WATCHDOG] == 0xFF


def test_reboot_clears_overload(chain, omx):
    from dynamixel_sdk import COMM_SUCCESS, PacketHandler, PortHandler

    chain.inject(12, "overload")
    port = PortHandler(chain.port)
    assert port.openPort() and port.setBaudRate(BAUD)
    try:
        ph = PacketHandler(2.0)
        value, comm, err = ph.read1ByteTxRx(port, 12, 70)
        assert comm == COMM_SUCCESS and value == 0x20 and err & 0x80
        comm, err = ph.reboot(port, 12)
        assert comm == COMM_SUCCESS
        value, comm, err = ph.read1ByteTxRx(port, 12, 70)
        assert comm == COMM_SUCCESS and value == 0 and err == 0
    finally:
        port.closePort()


def test_connect_retries_a_setup_write_whose_reply_was_lost(chain, omx):
    # A lost status packet (bus glitch, or a loaded host that read the port late) is
    # retried; the servo still ends configured and the run plays.
    chain.drop_replies(omx.servo_ids[0], 2)
    d = _driver(chain, omx)
    try:
        report = _play(d, omx, duration_s=0.5)
    finally:
        d.close()
    assert report.completed, report.stop_reason


def test_connect_gives_up_on_a_servo_that_keeps_losing_replies(chain, omx):
    chain.drop_replies(omx.servo_ids[0], 1000)
    with pytest.raises(DriverError, match=f"servo {omx.servo_ids[0]}: torque off"):
        _driver(chain, omx)
