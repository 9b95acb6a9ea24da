"""Feetech's own SDK (ftservo-python-sdk, module scservo_sdk) talks to our STS3215 emulator:
a client we did not write, against the vendor's memory table."""

from __future__ import annotations

import pytest

from firmware_iface.feetech import FeetechChainEmulator
from firmware_iface.feetech.memory_table import STS3215_TABLE

sdk = pytest.importorskip("scservo_sdk", reason="ftservo-python-sdk is not installed (pip install '.[test]')")

IDS = [1, 2, 3]
OK = sdk.COMM_SUCCESS


@pytest.fixture
def chain(monkeypatch):
    # The SDK waits its latency timer (50 ms) plus the bytes' time for a reply, sized for a
    # servo that answers in microseconds. Ours is a thread on a machine the other test workers
    # load: a wider window tests the same bytes and never a shorter reply.
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 250)
    with FeetechChainEmulator(IDS) as emulator:
        handler = sdk.PortHandler(emulator.port)
        assert handler.openPort() and handler.setBaudRate(1_000_000)
        yield emulator, sdk.sms_sts(handler)
        handler.closePort()


def test_ping_reads_the_model_number_777(chain):
    _, servos = chain
    for device_id in IDS:
        assert servos.ping(device_id) == (777, OK, 0)
    assert servos.ping(9)[1] == sdk.COMM_RX_TIMEOUT  # nobody there


def test_read_write_and_the_sign_magnitude_offset(chain):
    emulator, servos = chain
    assert servos.write2ByteTxRx(2, 42, 3000) == (OK, 0)
    assert servos.read2ByteTxRx(2, 42) == (3000, OK, 0)
    # The homing offset's sign is bit 11: the SDK's own encoding, and the servo's present
    # position follows it (present = actual - offset).
    assert servos.write2ByteTxRx(2, 31, servos.scs_toscs(-100, 11)) == (OK, 0)
    assert emulator.servo(2).get("homing_offset") == -100
    raw, result, error = servos.read2ByteTxRx(2, 31)
    assert (raw, servos.scs_tohost(raw, 11), result, error) == (0x800 | 100, -100, OK, 0)
    assert servos.ReadPos(2) == (2148, OK, 0)


def test_group_sync_write_and_read(chain):
    emulator, servos = chain
    writer = sdk.GroupSyncWrite(servos, 42, 2)
    for device_id in IDS:
        assert writer.addParam(device_id, [servos.scs_lobyte(2000 + device_id), servos.scs_hibyte(2000 + device_id)])
    assert writer.txPacket() == OK
    reader = sdk.GroupSyncRead(servos, 42, 2)
    for device_id in IDS:
        assert reader.addParam(device_id)
    assert reader.txRxPacket() == OK
    assert [reader.isAvailable(i, 42, 2) for i in IDS] == [(True, 0)] * 3
    assert [reader.getData(i, 42, 2) for i in IDS] == [2000 + i for i in IDS]


def test_reg_write_waits_for_the_action(chain):
    emulator, servos = chain
    assert servos.RegWritePosEx(1, 1500, 0, 0) == (OK, 0)
    assert servos.read2ByteTxRx(1, 42) == (2048, OK, 0)
    assert servos.read1ByteTxRx(1, 64) == (1, OK, 0)  # the async write flag
    assert servos.RegAction() == OK  # broadcast: no reply
    assert servos.read2ByteTxRx(1, 42) == (1500, OK, 0)
    assert servos.read1ByteTxRx(1, 64) == (0, OK, 0)


def test_an_out_of_range_write_is_answered_plainly_and_not_taken(chain):
    emulator, servos = chain
    # The status byte has no range bit: the reply is the ordinary one, the value is not taken.
    assert servos.write2ByteTxRx(3, 11, 5000) == (OK, 0)  # max angle limit: 1..4095
    assert servos.read2ByteTxRx(3, 11) == (4095, OK, 0)
    assert servos.write1ByteTxRx(3, 56, 7) == (OK, 0)  # present position: read-only
    assert [r.register for r in emulator.refusals] == ["max_angle_limit", "present_position"]


def test_the_eeprom_lock_decides_what_a_power_cycle_keeps(chain):
    emulator, servos = chain
    limit = STS3215_TABLE["min_angle_limit"].address
    assert servos.LockEprom(1) == (OK, 0)  # Lock = 1: written, not saved
    assert servos.write2ByteTxRx(1, limit, 1000) == (OK, 0)
    assert servos.read2ByteTxRx(1, limit) == (1000, OK, 0)
    emulator.power_cycle(1)
    assert servos.read2ByteTxRx(1, limit) == (0, OK, 0)
    assert servos.unLockEprom(1) == (OK, 0)  # Lock = 0: saved
    assert servos.write2ByteTxRx(1, limit, 1000) == (OK, 0)
    emulator.power_cycle(1)
    assert servos.read2ByteTxRx(1, limit) == (1000, OK, 0)


def test_a_status_bit_reaches_the_sdk_in_the_error_byte(chain):
    emulator, servos = chain
    assert servos.write1ByteTxRx(2, 40, 1) == (OK, 0)
    emulator.inject_hardware_error(2)  # overload: in the default unloading condition
    position, result, error = servos.ReadPos(2)
    assert (result, error) == (OK, sdk.ERRBIT_OVERLOAD)
    assert servos.getRxPacketError(error) == "[ServoStatus] Overload error!"
    assert servos.read1ByteTxRx(2, 40) == (0, OK, sdk.ERRBIT_OVERLOAD)  # torque dropped
