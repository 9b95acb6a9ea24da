"""Our Feetech client against the emulated STS3215 chain: fields by name, the EEPROM written to
stay, limits, line faults retried and counted, status bits raised as hardware alerts."""

from __future__ import annotations

import pytest

from firmware_iface.feetech import FeetechChainEmulator, FeetechClient, HardwareAlert, LineFaults
from firmware_iface.feetech.memory_table import LOCKED
from firmware_iface.serial_bus.errors import ResponseTimeout
from hal.clock import ManualClock

IDS = [1, 2, 3]


@pytest.fixture
def clock() -> ManualClock:
    return ManualClock()


@pytest.fixture
def emulator(clock):
    with FeetechChainEmulator(IDS, clock=clock, faults=LineFaults(seed=4)) as emu:
        yield emu


@pytest.fixture
def client(emulator):
    with FeetechClient(emulator.port, timeout_s=0.2, retries=2) as sts:
        yield sts


def test_ping_names_the_model_and_firmware(client):
    found = client.ping(2)
    assert (found.id, found.model_number, found.firmware_version) == (2, 777, 3 << 8 | 6)


def test_limits_are_written_to_stay_and_the_servo_stops_at_them(client, emulator, clock):
    client.set_position_mode(1)
    client.write_position_limits(1, 1000, 3000)
    assert client.read_register(1, "lock") == LOCKED
    emulator.power_cycle(1)
    assert (client.read_register(1, "min_angle_limit"), client.read_register(1, "max_angle_limit")) == (1000, 3000)
    client.set_torque(1, True)
    client.sync_write_register("goal_position", {1: 3500})  # beyond the limit: kept, not reached
    assert client.read_register(1, "goal_position") == 3500
    clock.advance(2.0)
    assert client.read_register(1, "present_position") == 3000
    assert emulator.goal_log[-1].applied == 3000


def test_a_value_outside_the_vendors_range_is_not_sent(client, emulator):
    with pytest.raises(ValueError, match=r"max_angle_limit \(address 11\) = 5000 not written; allowed 1..4095"):
        client.write_register(1, "max_angle_limit", 5000)
    with pytest.raises(ValueError, match="read-only"):
        client.write_register(1, "present_position", 5)


def test_sync_read_of_signed_fields_and_the_homing_offset(client):
    client.write_eeprom(2, {"homing_offset": -48})
    assert client.sync_read_register("present_position", IDS) == {1: 2048, 2: 2096, 3: 2048}
    assert client.read_register(2, "homing_offset") == -48


def test_lost_replies_are_retried_and_counted(client, emulator):
    emulator.faults.drop_p = 0.2
    for _ in range(10):
        assert client.sync_read_register("present_position", IDS, retries=8) == dict.fromkeys(IDS, 2048)
    # Every lost reply is counted (a sync read losing two in one attempt counts one timeout).
    assert emulator.faults.injected["dropped"] > 0 and client.stats.timeouts > 0
    assert client.stats.retries >= 1 and client.stats.failures == 0


def test_a_silent_servo_times_out_after_its_retries(client):
    with pytest.raises(ResponseTimeout, match="id 9"):
        client.read_register(9, "present_position", retries=0)
    assert client.stats.failures == 1


def test_a_status_bit_is_a_hardware_alert_with_its_name(client, emulator):
    client.set_torque(3, True)
    emulator.inject_hardware_error(3)
    with pytest.raises(HardwareAlert, match="servo id 3 raised a hardware alert: overload"):
        client.read_register(3, "present_position")
    assert client.read_hardware_error(3) == (32, ("overload",))
    assert emulator.servo(3).get("torque_enable") == 0
