"""The emulated servo's firmware rules, exercised through `handle()` without a pty."""

from __future__ import annotations

import struct

import pytest

from firmware_iface.dynamixel import DynamixelChainEmulator, LineFaults, protocol
from firmware_iface.dynamixel.protocol import Packet, PacketDecoder
from hal.clock import ManualClock


@pytest.fixture
def chain():
    emulator = DynamixelChainEmulator([1, 2], clock=ManualClock())
    yield emulator
    emulator.close()


def ask(chain: DynamixelChainEmulator, frame: bytes) -> list[protocol.StatusPacket]:
    decoder = PacketDecoder()
    decoder.feed(frame)
    (packet,) = list(decoder)
    out = PacketDecoder()
    for reply in chain.handle(packet):
        out.feed(reply)
    return [protocol.decode_status(p) for p in out]


def u32(value: int) -> bytes:
    return struct.pack("<i", value)


def test_broadcast_ping_answers_in_id_order(chain):
    assert [s.id for s in ask(chain, protocol.ping(0xFE))] == [1, 2]


def test_read_only_register_is_refused(chain):
    (status,) = ask(chain, protocol.write(1, 132, u32(7)))
    assert status.error_number == 7


def test_reboot_restores_ram_and_keeps_eeprom(chain):
    ask(chain, protocol.write(1, 48, u32(3000)))
    ask(chain, protocol.write(1, 65, b"\x01"))
    ask(chain, protocol.reboot(1))
    assert chain.servo(1).get("max_position_limit") == 3000
    assert chain.servo(1).get("led") == 0


def test_status_return_level_one_answers_reads_only(chain):
    ask(chain, protocol.write(2, 68, b"\x01"))
    assert ask(chain, protocol.write(2, 65, b"\x01")) == []
    assert ask(chain, protocol.read(2, 65, 1))[0].params == b"\x01"


def test_an_out_of_limit_goal_is_refused_and_the_clamp_knob_clamps_it():
    for clamp, error, applied in ((False, 6, None), (True, 0, 4095)):
        emulator = DynamixelChainEmulator([1], clock=ManualClock(), clamp_goals=clamp)
        try:
            (status,) = ask(emulator, protocol.write(1, 116, u32(5000)))
            assert status.error_number == error
            assert emulator.goal_log[-1].received == 5000 and emulator.goal_log[-1].applied == applied
            assert emulator.servo(1).get("goal_position") == (2048 if applied is None else applied)
        finally:
            emulator.close()


def test_unknown_instruction_is_an_instruction_error(chain):
    (status,) = ask(chain, protocol.encode_packet(1, 0x77))
    assert status.error_number == 2


def test_line_faults_are_seeded():
    draws = []
    for _ in range(2):
        faults = LineFaults(drop_p=0.5, corrupt_p=0.3, seed=11)
        draws.append([faults.apply(protocol.status(1)) for _ in range(20)])
    assert draws[0] == draws[1]
    assert any(frame is None for frame, _ in draws[0])


def test_servo_chain_rejects_unknown_id(chain):
    with pytest.raises(KeyError):
        chain.servo(9)
    assert chain.handle(Packet(9, protocol.PING)) == []


def test_present_position_adds_the_encoder_offset_and_the_homing_offset():
    emulator = DynamixelChainEmulator([1], clock=ManualClock(), encoder_offset_ticks={1: 300})
    try:
        emulator.set_joint_ticks(1, 1000)
        assert struct.unpack("<i", ask(emulator, protocol.read(1, 132, 4))[0].params) == (1300,)
        assert ask(emulator, protocol.write(1, 20, u32(-250)))[0].error_number == 0
        assert struct.unpack("<i", ask(emulator, protocol.read(1, 132, 4))[0].params) == (1050,)
        # Goals are in the same frame: a goal of 1550 sends the joint to 1500 true ticks.
        ask(emulator, protocol.write(1, 64, b"\x01"))
        ask(emulator, protocol.write(1, 116, u32(1550)))
        assert emulator.servo(1).goal_joint_ticks() == 1500
        ask(emulator, protocol.reboot(1))  # Homing Offset is EEPROM: it survives a reboot
        assert emulator.servo(1).get("homing_offset") == -250
    finally:
        emulator.close()


def test_fast_sync_read_reply_decodes_slot_by_slot(chain):
    chain.set_joint_ticks(1, 1111)
    chain.set_joint_ticks(2, 0x00FDFFFF & 0xFFF)  # any value: a fast reply is read by position
    (frame,) = chain.handle(Packet(0xFE, protocol.FAST_SYNC_READ, struct.pack("<HH", 132, 4) + bytes([1, 2])))
    decoder = PacketDecoder()
    decoder.feed(frame)
    slots = protocol.decode_fast_status(decoder.next_packet(), {1: 4, 2: 4})
    assert [(s.id, s.error, struct.unpack("<i", s.params)[0]) for s in slots] == [(1, 0, 1111), (2, 0, 0xFFF)]
    broken = bytearray(frame)
    broken[13] ^= 1  # the first slot's CRC no longer matches its bytes
    broken[-2:] = struct.pack("<H", protocol.crc16(bytes(broken[:-2])))
    decoder.feed(bytes(broken))
    with pytest.raises(protocol.ChecksumError):
        protocol.decode_fast_status(decoder.next_packet(), {1: 4, 2: 4})


def test_bulk_write_and_bulk_read_each_servo_its_own_item(chain):
    assert ask(chain, protocol.bulk_write([(1, 65, b"\x01"), (2, 112, u32(77))])) == []  # no one answers
    replies = ask(chain, protocol.bulk_read([(2, 112, 4), (1, 65, 1)]))
    assert [(s.id, s.params) for s in replies] == [(2, u32(77)), (1, b"\x01")]


def test_the_logs_are_bounded_and_count_everything():
    emulator = DynamixelChainEmulator([1], clock=ManualClock(), log_limit=5)
    try:
        for goal in range(2000, 2012):
            ask(emulator, protocol.write(1, 116, u32(goal)))
        assert len(emulator.goal_log) == 5 and emulator.goal_log.total == 12
        assert [g.received for g in emulator.goal_log[-2:]] == [2010, 2011]
    finally:
        emulator.close()


def test_a_fast_read_longer_than_a_packet_is_not_sent_and_the_chain_serves_on(chain):
    # 0xFFFF bytes of each of two servos: refused (past the table), but the reply would not fit.
    assert chain.handle(Packet(0xFE, protocol.FAST_SYNC_READ, struct.pack("<HH", 0, 600) + bytes([1, 2]))) == []
    assert chain.chain.oversized_replies == 1 and chain.handler_faults == {}
    assert [s.id for s in ask(chain, protocol.ping(0xFE))] == [1, 2]
