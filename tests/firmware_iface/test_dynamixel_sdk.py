"""ROBOTIS' own dynamixel-sdk talks to our emulator: a client we did not write."""

from __future__ import annotations

import pytest

from firmware_iface.dynamixel import DynamixelChainEmulator, protocol
from firmware_iface.dynamixel.models import by_name
from tests.firmware_iface.dynamixel_manual import MANUAL_MODELS

sdk = pytest.importorskip("dynamixel_sdk", reason="dynamixel-sdk is not installed (pip install '.[test]')")

IDS = [1, 2, 3, 4, 5, 6]


@pytest.fixture
def port(monkeypatch):
    # The SDK waits 2 x its latency timer (16 ms) + 2 ms for a reply, sized for a servo that
    # answers in microseconds. Our servo is a thread on a machine the other test workers load,
    # which can miss 34 ms: a wider window tests the same bytes and never a shorter reply.
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 250)
    with DynamixelChainEmulator(IDS) as emulator:
        handler = sdk.PortHandler(emulator.port)
        assert handler.openPort() and handler.setBaudRate(57600)
        handler.emulator = emulator
        yield handler
        handler.closePort()


@pytest.fixture
def packets():
    return sdk.PacketHandler(2.0)


def test_ping_and_broadcast_ping(port, packets):
    assert packets.ping(port, 1) == (1020, sdk.COMM_SUCCESS, 0)
    found, result = packets.broadcastPing(port)
    assert result == sdk.COMM_SUCCESS and sorted(found) == IDS


def test_read_write_and_the_access_error(port, packets):
    assert packets.write1ByteTxRx(port, 2, 64, 1) == (sdk.COMM_SUCCESS, 0)
    assert packets.write4ByteTxRx(port, 2, 116, 3000) == (sdk.COMM_SUCCESS, 0)
    assert packets.read4ByteTxRx(port, 2, 116) == (3000, sdk.COMM_SUCCESS, 0)
    assert packets.read2ByteTxRx(port, 2, 0) == (1020, sdk.COMM_SUCCESS, 0)
    # Operating mode is EEPROM: refused while torque is on, with the SDK's own error number.
    assert packets.write1ByteTxRx(port, 2, 11, 1) == (sdk.COMM_SUCCESS, sdk.ERRNUM_ACCESS)


def test_group_sync_write_and_read(port, packets):
    writer = sdk.GroupSyncWrite(port, packets, 116, 4)
    for device_id in IDS:
        assert writer.addParam(device_id, list((2000 + device_id).to_bytes(4, "little")))
    assert writer.txPacket() == sdk.COMM_SUCCESS
    reader = sdk.GroupSyncRead(port, packets, 116, 4)
    for device_id in IDS:
        reader.addParam(device_id)
    assert reader.txRxPacket() == sdk.COMM_SUCCESS
    assert [reader.getData(i, 116, 4) for i in IDS] == [2000 + i for i in IDS]


def test_sdk_stuffing_equals_ours(port, packets):
    # The value's bytes FF FF FD FF must be stuffed: -131073 is a goal extended position mode
    # allows. The SDK's txPacket drops the stuffed copy that addStuffing returns (it sends the
    # frame unstuffed); our decoder takes that too.
    value = -131073
    assert value.to_bytes(4, "little", signed=True) == b"\xff\xff\xfd\xff"
    assert packets.write1ByteTxRx(port, 3, 11, 4) == (sdk.COMM_SUCCESS, 0)
    assert packets.write4ByteTxRx(port, 3, 116, value & 0xFFFFFFFF) == (sdk.COMM_SUCCESS, 0)
    assert port.emulator.goal_log[-1].received == value
    unstuffed = [*protocol.HEADER, 3, 9, 0, protocol.WRITE, 116, 0, 0xFF, 0xFF, 0xFD, 0xFF, 0, 0]
    stuffed = packets.addStuffing(unstuffed)
    total = (stuffed[5] | stuffed[6] << 8) + 7
    crc = packets.updateCRC(0, stuffed, total - 2)
    stuffed[total - 2 : total] = [crc & 0xFF, crc >> 8]
    assert bytes(stuffed[:total]) == protocol.write(3, 116, value.to_bytes(4, "little", signed=True))


# --- the e-manual's control table, item by item -------------------------------------------------
# (name, address, size, lowest, highest) as the XM430-W350 e-manual gives them; written here
# from the manual, not from our table, so a wrong rule in the emulator fails.
MANUAL_RANGES = [
    ("id", 7, 1, 0, 252), ("baud_rate", 8, 1, 0, 7), ("return_delay_time", 9, 1, 0, 254),
    ("protocol_type", 13, 1, 1, 2), ("homing_offset", 20, 4, -1_044_479, 1_044_479),
    ("moving_threshold", 24, 4, 0, 1023), ("temperature_limit", 31, 1, 0, 100),
    ("max_voltage_limit", 32, 2, 95, 160), ("min_voltage_limit", 34, 2, 95, 160),
    ("pwm_limit", 36, 2, 0, 885), ("current_limit", 38, 2, 0, 1193), ("velocity_limit", 44, 4, 0, 1023),
    ("max_position_limit", 48, 4, 0, 4095), ("min_position_limit", 52, 4, 0, 4095),
    ("torque_enable", 64, 1, 0, 1), ("led", 65, 1, 0, 1), ("status_return_level", 68, 1, 0, 2),
    ("velocity_i_gain", 76, 2, 0, 16383), ("velocity_p_gain", 78, 2, 0, 16383),
    ("position_d_gain", 80, 2, 0, 16383), ("position_i_gain", 82, 2, 0, 16383),
    ("position_p_gain", 84, 2, 0, 16383), ("feedforward_2nd_gain", 88, 2, 0, 16383),
    ("feedforward_1st_gain", 90, 2, 0, 16383), ("bus_watchdog", 98, 1, 0, 127),
    ("profile_acceleration", 108, 4, 0, 32767), ("profile_velocity", 112, 4, 0, 32767),
]
# (name, address, values the manual allows, values it does not): enumerations and bit fields.
MANUAL_VALUES = [
    ("operating_mode", 11, [0, 1, 3, 4, 5, 16], [2, 6, 15, 17, 255]),
    ("drive_mode", 10, [0, 1, 4, 5, 8, 13], [2, 16, 255]),
    ("shutdown", 63, [0, 1, 4, 52, 61], [2, 64, 255]),
]


def write_sized(packets, port, device_id: int, address: int, size: int, value: int) -> tuple[int, int]:
    raw = value & ((1 << (8 * size)) - 1)
    write = {1: packets.write1ByteTxRx, 2: packets.write2ByteTxRx, 4: packets.write4ByteTxRx}[size]
    return write(port, device_id, address, raw)


def read_sized(packets, port, device_id: int, address: int, size: int) -> int:
    read = {1: packets.read1ByteTxRx, 2: packets.read2ByteTxRx, 4: packets.read4ByteTxRx}[size]
    value, result, error = read(port, device_id, address)
    assert (result, error) == (sdk.COMM_SUCCESS, 0)
    return value


@pytest.mark.parametrize(("name", "address", "size", "low", "high"), MANUAL_RANGES, ids=[r[0] for r in MANUAL_RANGES])
def test_each_item_takes_its_range_and_refuses_beyond_it_with_a_data_range_error(port, packets, name, address,
                                                                              size, low, high):
    device = 2
    for bad in (low - 1, high + 1):
        if -(1 << (8 * size - 1)) <= bad < (1 << (8 * size)):  # a value the item's bytes can carry
            assert write_sized(packets, port, device, address, size, bad) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_RANGE)
    mask = (1 << (8 * size)) - 1
    for good in (high, low):
        if name == "status_return_level" and good == 0:  # from now on it answers pings only
            assert write_sized(packets, port, device, address, size, good)[0] == sdk.COMM_RX_TIMEOUT
            assert port.emulator.servo(device).get(name) == 0
            continue
        assert write_sized(packets, port, device, address, size, good) == (sdk.COMM_SUCCESS, 0)
        if name == "id":  # it answers as addressed, then goes by its new id
            device = good
        elif name != "torque_enable":
            assert read_sized(packets, port, device, address, size) == good & mask


@pytest.mark.parametrize(("name", "address", "good", "bad"), MANUAL_VALUES, ids=[v[0] for v in MANUAL_VALUES])
def test_enumerations_and_bit_fields_take_only_the_manuals_values(port, packets, name, address, good, bad):
    for value in bad:
        assert packets.write1ByteTxRx(port, 1, address, value) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_RANGE)
    for value in good:
        assert packets.write1ByteTxRx(port, 1, address, value) == (sdk.COMM_SUCCESS, 0)
        assert packets.read1ByteTxRx(port, 1, address) == (value, sdk.COMM_SUCCESS, 0)


def test_goals_beyond_their_limit_registers_are_a_data_limit_error(port, packets):
    assert packets.write2ByteTxRx(port, 1, 36, 300) == (sdk.COMM_SUCCESS, 0)  # PWM limit
    assert packets.write2ByteTxRx(port, 1, 100, 301) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_LIMIT)
    assert packets.write2ByteTxRx(port, 1, 100, (-301) & 0xFFFF) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_LIMIT)
    assert packets.write2ByteTxRx(port, 1, 100, (-300) & 0xFFFF) == (sdk.COMM_SUCCESS, 0)
    assert packets.write2ByteTxRx(port, 1, 102, 1194) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_LIMIT)  # current
    assert packets.write4ByteTxRx(port, 1, 44, 100) == (sdk.COMM_SUCCESS, 0)  # velocity limit
    assert packets.write4ByteTxRx(port, 1, 104, 101) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_LIMIT)
    assert packets.write4ByteTxRx(port, 1, 104, 100) == (sdk.COMM_SUCCESS, 0)
    # Goal Position in position mode: within [Min, Max Position Limit], refused (not clamped) beyond.
    assert packets.write4ByteTxRx(port, 1, 48, 3000) == (sdk.COMM_SUCCESS, 0)
    assert packets.write4ByteTxRx(port, 1, 52, 1000) == (sdk.COMM_SUCCESS, 0)
    for goal in (999, 3001, 4096):
        assert packets.write4ByteTxRx(port, 1, 116, goal) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_LIMIT)
    assert packets.read4ByteTxRx(port, 1, 116) == (2048, sdk.COMM_SUCCESS, 0)  # unchanged
    assert packets.write4ByteTxRx(port, 1, 116, 3000) == (sdk.COMM_SUCCESS, 0)
    # Extended position mode: the manual's +-1,048,575, and beyond it a range error.
    assert packets.write1ByteTxRx(port, 1, 11, 4) == (sdk.COMM_SUCCESS, 0)
    assert packets.write4ByteTxRx(port, 1, 116, 1_048_575) == (sdk.COMM_SUCCESS, 0)
    assert packets.write4ByteTxRx(port, 1, 116, 1_048_576) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_RANGE)
    reasons = [r.reason for r in port.emulator.refusals]
    assert "servo id 1: goal_position = 999 refused; position mode allows 1000..3000 " \
        "(Min/Max Position Limit)" in reasons


def test_wrong_lengths_read_only_items_and_locked_eeprom(port, packets):
    assert packets.write2ByteTxRx(port, 1, 116, 100) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_LENGTH)  # half a goal
    assert packets.write4ByteTxRx(port, 1, 118, 100) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_LENGTH)  # straddles
    assert packets.write4ByteTxRx(port, 1, 132, 100) == (sdk.COMM_SUCCESS, sdk.ERRNUM_ACCESS)  # present position
    assert packets.write2ByteTxRx(port, 1, 0, 1030) == (sdk.COMM_SUCCESS, sdk.ERRNUM_ACCESS)  # model number
    assert packets.write1ByteTxRx(port, 1, 14, 1) == (sdk.COMM_SUCCESS, sdk.ERRNUM_ACCESS)  # no item there
    assert packets.readTxRx(port, 1, 700, 4)[1:] == (sdk.COMM_SUCCESS, sdk.ERRNUM_ACCESS)  # past the table
    assert packets.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    for address, size, value in ((20, 4, 10), (48, 4, 3000), (7, 1, 9), (8, 1, 3)):  # EEPROM, torque on
        assert write_sized(packets, port, 1, address, size, value) == (sdk.COMM_SUCCESS, sdk.ERRNUM_ACCESS)
    assert packets.write1ByteTxRx(port, 1, 64, 0) == (sdk.COMM_SUCCESS, 0)
    assert packets.write4ByteTxRx(port, 1, 20, 10) == (sdk.COMM_SUCCESS, 0)


def test_an_unknown_instruction_a_bad_crc_and_the_alert_bit(port, packets):
    raw = [*protocol.HEADER, 1, 3, 0, 0x77, 0, 0]  # instruction 0x77 exists in no manual
    rx, result, error = packets.txRxPacket(port, raw)
    assert (result, error) == (sdk.COMM_SUCCESS, sdk.ERRNUM_INSTRUCTION)
    frame = bytearray(protocol.read(2, 132, 4))
    frame[-1] ^= 0xFF  # the servo sees the CRC fail, and says so
    assert port.writePort(list(frame)) == len(frame)
    port.setPacketTimeout(20)
    rx, result = packets.rxPacket(port, False)
    assert result == sdk.COMM_SUCCESS and (rx[4], rx[8]) == (2, sdk.ERRNUM_CRC)
    port.emulator.inject_hardware_error(3)
    assert packets.ping(port, 3) == (1020, sdk.COMM_SUCCESS, 0x80)  # the alert bit: a hardware error
    assert packets.read1ByteTxRx(port, 3, 70) == (1 << 5, sdk.COMM_SUCCESS, 0x80)  # overload
    assert packets.write1ByteTxRx(port, 3, 64, 1) == (sdk.COMM_SUCCESS, 0x80 | sdk.ERRNUM_RESULT_FAIL)
    assert packets.reboot(port, 3) == (sdk.COMM_SUCCESS, 0x80)  # answers, then restarts clear
    assert packets.ping(port, 3) == (1020, sdk.COMM_SUCCESS, 0)


# --- every instruction, through the SDK -----------------------------------------------------------


def test_reg_write_waits_for_action(port, packets):
    assert packets.regWriteTxRx(port, 4, 65, 1, [1]) == (sdk.COMM_SUCCESS, 0)
    assert packets.read1ByteTxRx(port, 4, 69) == (1, sdk.COMM_SUCCESS, 0)  # registered instruction
    assert packets.read1ByteTxRx(port, 4, 65) == (0, sdk.COMM_SUCCESS, 0)  # not yet
    assert packets.action(port, sdk.BROADCAST_ID) == sdk.COMM_SUCCESS
    assert packets.read1ByteTxRx(port, 4, 65) == (1, sdk.COMM_SUCCESS, 0)
    assert packets.read1ByteTxRx(port, 4, 69) == (0, sdk.COMM_SUCCESS, 0)
    # A registered write is checked when it acts, as any write: LED 2 is out of range.
    assert packets.regWriteTxRx(port, 4, 65, 1, [2]) == (sdk.COMM_SUCCESS, 0)
    assert packets.action(port, sdk.BROADCAST_ID) == sdk.COMM_SUCCESS
    assert packets.read1ByteTxRx(port, 4, 65) == (1, sdk.COMM_SUCCESS, 0)
    assert port.emulator.refusals[-1].reason == "servo id 4: led = 2 refused; allowed 0..1"


@pytest.mark.parametrize(("option", "id_after", "baud_after"), [(0xFF, 1, 1), (0x01, 5, 1), (0x02, 5, 3)])
def test_factory_reset_keeps_what_its_option_says(port, packets, option, id_after, baud_after):
    assert packets.write4ByteTxRx(port, 5, 20, 1234) == (sdk.COMM_SUCCESS, 0)  # homing offset
    assert packets.write1ByteTxRx(port, 5, 8, 3) == (sdk.COMM_SUCCESS, 0)  # baud rate 1 M (emulated)
    assert packets.factoryReset(port, 5, option) == (sdk.COMM_SUCCESS, 0)
    servo = next(s for s in port.emulator.servos if s.get("homing_offset") == 0 and s.id == id_after
                 and s.get("baud_rate") == baud_after and s.get("model_number") == 1020)
    assert servo is not None
    assert packets.factoryReset(port, 6, 0x03) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_RANGE)


def test_a_broadcast_factory_reset_of_everything_is_ignored(port, packets):
    assert packets.write4ByteTxRx(port, 2, 20, 77) == (sdk.COMM_SUCCESS, 0)
    packets.factoryReset(port, sdk.BROADCAST_ID, 0xFF)  # no servo answers a broadcast
    assert packets.read4ByteTxRx(port, 2, 20) == (77, sdk.COMM_SUCCESS, 0)
    assert sorted(packets.broadcastPing(port)[0]) == IDS


def test_clear_multi_turn_brings_present_position_into_one_turn(port, packets):
    port.emulator.set_joint_ticks(1, 3 * 4096 + 500)
    assert packets.read4ByteTxRx(port, 1, 132) == (3 * 4096 + 500, sdk.COMM_SUCCESS, 0)
    assert packets.clearMultiTurn(port, 1) == (sdk.COMM_SUCCESS, 0)
    assert packets.read4ByteTxRx(port, 1, 132) == (500, sdk.COMM_SUCCESS, 0)


def test_group_bulk_write_and_bulk_read(port, packets):
    writer = sdk.GroupBulkWrite(port, packets)
    assert writer.addParam(1, 65, 1, [1]) and writer.addParam(2, 112, 4, list((321).to_bytes(4, "little")))
    assert writer.txPacket() == sdk.COMM_SUCCESS
    reader = sdk.GroupBulkRead(port, packets)
    assert reader.addParam(1, 65, 1) and reader.addParam(2, 112, 4) and reader.addParam(3, 0, 2)
    assert reader.txRxPacket() == sdk.COMM_SUCCESS
    assert (reader.getData(1, 65, 1), reader.getData(2, 112, 4), reader.getData(3, 0, 2)) == (1, 321, 1020)
    assert reader.fastBulkRead() == sdk.COMM_SUCCESS  # the same in one status packet (0x9A)
    assert (reader.getData(1, 65, 1), reader.getData(2, 112, 4), reader.getData(3, 0, 2)) == (1, 321, 1020)


def test_group_fast_sync_read_is_one_status_packet_for_the_chain(port, packets):
    for device_id in IDS:
        port.emulator.set_joint_ticks(device_id, 1000 + device_id)
    reader = sdk.GroupSyncRead(port, packets, 132, 4)
    for device_id in IDS:
        reader.addParam(device_id)
    assert reader.fastSyncRead() == sdk.COMM_SUCCESS
    assert [reader.getData(i, 132, 4) for i in IDS] == [1000 + i for i in IDS]
    # One packet from the broadcast id: 8 + N (L + 4) bytes, each servo's slot with its own CRC.
    (reply,) = port.emulator.handle(protocol.Packet(protocol.BROADCAST_ID, protocol.FAST_SYNC_READ,
                                                    bytes([132, 0, 4, 0, *IDS])))
    assert len(reply) == 8 + len(IDS) * (4 + 4) and reply[4] == protocol.BROADCAST_ID


def test_firmware_without_fast_sync_read_answers_an_instruction_error():
    with DynamixelChainEmulator(IDS, fast_sync_read=False) as emulator:
        handler = sdk.PortHandler(emulator.port)
        assert handler.openPort() and handler.setBaudRate(57600)
        try:
            packets = sdk.PacketHandler(2.0)
            reader = sdk.GroupSyncRead(handler, packets, 132, 4)
            for device_id in IDS:
                reader.addParam(device_id)
            assert reader.fastSyncReadTxPacket() == sdk.COMM_SUCCESS
            rx, result = packets.rxPacket(handler, False)
            assert result == sdk.COMM_SUCCESS and (rx[4], rx[8]) == (1, sdk.ERRNUM_INSTRUCTION)
            assert reader.txRxPacket() == sdk.COMM_SUCCESS  # the plain sync read still works
        finally:
            handler.closePort()


# --- every model of the X series, through the SDK --------------------------------------------------
# One chain with one servo of each model (ids 1..9), shared by the cases: each case touches only
# its own servo, and a refused write changes nothing.
MODEL_IDS = {name: k for k, name in enumerate(MANUAL_MODELS, start=1)}


@pytest.fixture(scope="module")
def every_model():
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sdk.port_handler, "LATENCY_TIMER", 250)  # as in `port`
        models = [by_name(name) for name in MANUAL_MODELS]
        with DynamixelChainEmulator(list(MODEL_IDS.values()), models=models) as emulator:
            handler = sdk.PortHandler(emulator.port)
            assert handler.openPort() and handler.setBaudRate(57600)
            yield handler, sdk.PacketHandler(2.0)
            handler.closePort()


@pytest.mark.parametrize("name", MANUAL_MODELS)
def test_every_model_answers_with_its_number_and_its_manuals_ranges(every_model, name):
    port, packets = every_model
    device = MODEL_IDS[name]
    number, current, (_, velocity_high, velocity_default), (volt_low, volt_high) = MANUAL_MODELS[name]
    assert packets.ping(port, device) == (number, sdk.COMM_SUCCESS, 0)
    assert packets.read2ByteTxRx(port, device, 0) == (number, sdk.COMM_SUCCESS, 0)
    # Velocity Limit (44): the factory value, the model's top of range, and a range error past it.
    assert packets.read4ByteTxRx(port, device, 44) == (velocity_default, sdk.COMM_SUCCESS, 0)
    assert packets.write4ByteTxRx(port, device, 44, velocity_high) == (sdk.COMM_SUCCESS, 0)
    assert packets.write4ByteTxRx(port, device, 44, velocity_high + 1) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_RANGE)
    assert packets.write4ByteTxRx(port, device, 44, velocity_default) == (sdk.COMM_SUCCESS, 0)
    # Max Voltage Limit (32) in 0.1 V: a 5 V XL330 refuses what a 12 V servo takes.
    assert packets.write2ByteTxRx(port, device, 32, volt_low - 1) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_RANGE)
    assert packets.write2ByteTxRx(port, device, 32, volt_high + 1) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_RANGE)
    if current is None:
        # No current control: nothing at Current Limit (38), no current mode, a Present Load at 126.
        assert packets.write2ByteTxRx(port, device, 38, 100) == (sdk.COMM_SUCCESS, sdk.ERRNUM_ACCESS)
        assert packets.write1ByteTxRx(port, device, 11, 0) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_RANGE)
        assert packets.read2ByteTxRx(port, device, 126)[1:] == (sdk.COMM_SUCCESS, 0)
    else:
        low, high = current
        assert packets.read2ByteTxRx(port, device, 38) == (high, sdk.COMM_SUCCESS, 0)
        assert packets.write2ByteTxRx(port, device, 38, high + 1) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_RANGE)
        assert packets.write2ByteTxRx(port, device, 38, high // 2) == (sdk.COMM_SUCCESS, 0)
        # Goal Current (102) within +-Current Limit: a data limit error past it.
        assert packets.write2ByteTxRx(port, device, 102, high // 2 + 1) == (sdk.COMM_SUCCESS, sdk.ERRNUM_DATA_LIMIT)
        assert packets.write2ByteTxRx(port, device, 38, high) == (sdk.COMM_SUCCESS, 0)
