"""The emulated drive on its own, on a manual clock: motion, limits, heartbeats, faults."""

from __future__ import annotations

import can
import pytest

from firmware_iface.cia402 import Cia402Emulator, State
from firmware_iface.cia402.statemachine import SW_INTERNAL_LIMIT, SW_SETPOINT_ACK, SW_TARGET_REACHED
from hal.clock import ManualClock

from .cia402_helpers import channel, sdo_download, sdo_upload

NEW_SETPOINT = 0x1F


@pytest.fixture
def rig():
    ch = channel()
    with Cia402Emulator(node_ids=[1], channel=ch, clock=ManualClock()) as emulator:
        host = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
        try:
            yield emulator, emulator[1], host
        finally:
            host.shutdown()


def sdo(emulator, index, sub, value, size=4):
    emulator.on_frame(0x601, sdo_download(index, sub, value, size))


def enable(emulator):
    emulator.on_frame(0x000, bytes([0x01, 1]))
    emulator.advance(0.01)
    sdo(emulator, 0x6060, 0, 1, size=1)
    for cw in (0x06, 0x0F):
        sdo(emulator, 0x6040, 0, cw, size=2)


def setpoint(emulator, target):
    sdo(emulator, 0x607A, 0, target)
    sdo(emulator, 0x6040, 0, NEW_SETPOINT, size=2)
    sdo(emulator, 0x6040, 0, 0x0F, size=2)


def test_profile_move_respects_velocity_and_acceleration(rig):
    emulator, d, _ = rig
    sdo(emulator, 0x6081, 0, 1000)
    sdo(emulator, 0x6083, 0, 4000)
    sdo(emulator, 0x6084, 0, 4000)
    enable(emulator)
    assert d.state == State.OPERATION_ENABLED
    sdo(emulator, 0x607A, 0, 2000)
    sdo(emulator, 0x6040, 0, NEW_SETPOINT, size=2)
    assert d.statusword & SW_SETPOINT_ACK
    sdo(emulator, 0x6040, 0, 0x0F, size=2)
    assert not d.statusword & SW_SETPOINT_ACK  # handshake completed
    speeds, last = [], d.actual
    for _ in range(300):
        emulator.advance(0.01)
        speeds.append((d.actual - last) / 0.01)
        last = d.actual
    assert max(speeds) <= 1000 + 1e-6
    assert all(abs(b - a) <= 4000 * 0.01 + 1e-6 for a, b in zip(speeds, speeds[1:]))
    assert d.position_actual == 2000 and d.statusword & SW_TARGET_REACHED
    # 2000 counts at 1000 counts/s with 0.25 s ramps: about 2.25 s, so it took time.
    assert speeds.index(0.0, 5) > 150


def test_target_outside_software_limits_is_clamped_and_flagged(rig):
    emulator, d, _ = rig
    sdo(emulator, 0x607D, 1, -500)
    sdo(emulator, 0x607D, 2, 800)
    enable(emulator)
    setpoint(emulator, 5000)
    assert d.received_targets == [5000]
    assert d.clamped_targets == [(5000, 800)] and d.target == 800
    assert d.statusword & SW_INTERNAL_LIMIT
    emulator.advance(1.0)
    assert d.position_actual == 800
    setpoint(emulator, -100)
    assert not d.statusword & SW_INTERNAL_LIMIT


def test_heartbeat_producer_follows_the_emulator_clock(rig):
    emulator, d, host = rig
    sdo(emulator, 0x1017, 0, 100, size=2)
    while host.recv(0):
        pass
    emulator.advance(0.5)
    beats = []
    while (msg := host.recv(0.05)) is not None:
        if msg.arbitration_id == 0x701:
            beats.append(msg.data[0])
    assert len(beats) in (5, 6) and set(beats) == {0x7F}  # PRE-OPERATIONAL


def test_silent_host_faults_the_drive_with_emcy(rig):
    emulator, d, host = rig
    enable(emulator)
    sdo(emulator, 0x1016, 1, 0x7F << 16 | 100)
    emulator.advance(0.5)
    assert d.state == State.OPERATION_ENABLED  # no heartbeat seen yet: not monitoring
    emulator.on_frame(0x77F, bytes([0x05]))
    emulator.advance(0.08)
    emulator.on_frame(0x77F, bytes([0x05]))
    emulator.advance(0.08)
    assert d.state == State.OPERATION_ENABLED
    emulator.advance(0.05)
    assert d.state in (State.FAULT_REACTION_ACTIVE, State.FAULT)
    emulator.advance(0.01)
    assert d.state == State.FAULT and d.emcy_sent[-1] == 0x8130
    assert d.od_int(0x603F) == 0x8130 and d.od_int(0x1001) & 0x10


def test_stuck_joint_ends_in_following_error(rig):
    emulator, d, _ = rig
    sdo(emulator, 0x6065, 0, 300)
    enable(emulator)
    d.faults.stuck = True
    setpoint(emulator, 20000)
    emulator.advance(2.0)
    assert d.state == State.FAULT and d.emcy_sent[-1] == 0x8611
    assert d.position_actual == 0
    assert d.statusword & 0x2000  # following error bit


@pytest.mark.parametrize("kind, code", [("overload", 0x2310), ("following_error", 0x8611)])
def test_injected_faults_stop_the_drive_and_reset_clears_them(rig, kind, code):
    emulator, d, _ = rig
    enable(emulator)
    setpoint(emulator, 50000)
    emulator.advance(0.2)
    d.inject_fault(kind)
    where = d.actual
    emulator.advance(0.1)
    assert d.state == State.FAULT and d.actual == where
    assert d.emcy_sent[-1] == code
    sdo(emulator, 0x6040, 0, 0x00, size=2)
    sdo(emulator, 0x6040, 0, 0x80, size=2)
    assert d.state == State.SWITCH_ON_DISABLED and d.od_int(0x603F) == 0
    assert d.emcy_sent[-1] == 0x0000  # error reset


def test_dropped_and_delayed_sdo_replies_are_seeded(rig):
    emulator, d, host = rig
    d.faults.sdo_drop_rate = 1.0
    emulator.on_frame(0x601, sdo_upload(0x1000))
    assert host.recv(0.05) is None and d.sdo_replies_dropped == 1
    d.faults.sdo_drop_rate, d.faults.sdo_delay_rate, d.faults.sdo_delay_s = 0.0, 1.0, 0.2
    emulator.on_frame(0x601, sdo_upload(0x1000))
    assert host.recv(0.05) is None
    emulator.advance(0.25)
    reply = host.recv(0.2)
    assert reply.arbitration_id == 0x581 and reply.data[4:8] == bytes([0x92, 0x01, 0x02, 0x00])


def test_bus_off_drive_neither_hears_nor_answers(rig):
    emulator, d, host = rig
    d.faults.bus_off = True
    emulator.on_frame(0x601, sdo_upload(0x1000))
    emulator.on_frame(0x000, bytes([0x01, 0]))
    emulator.advance(0.3)
    assert host.recv(0.05) is None
    assert d.node.nmt.state == "PRE-OPERATIONAL"


def test_nmt_reset_node_reboots_to_defaults(rig):
    emulator, d, host = rig
    enable(emulator)
    sdo(emulator, 0x6081, 0, 1234)
    while host.recv(0):
        pass
    emulator.on_frame(0x000, bytes([0x81, 1]))
    boot = host.recv(0.2)
    assert boot.arbitration_id == 0x701 and bytes(boot.data) == b"\x00"
    assert d.node.nmt.state == "PRE-OPERATIONAL" and d.od_int(0x6081) == 10000
    emulator.advance(0.01)
    assert d.state == State.SWITCH_ON_DISABLED


def test_short_rpdo_is_refused_with_emcy(rig):
    emulator, d, _ = rig
    enable(emulator)
    emulator.on_frame(0x201, b"\x0f\x00")
    assert emulator.frame_errors == 1 and d.emcy_sent[-1] == 0x8210
    assert d.state == State.OPERATION_ENABLED
