"""Our Protocol 2.0 frames against the worked examples of the ROBOTIS e-Manual, byte for byte."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_iface.dynamixel import protocol
from firmware_iface.dynamixel.errors import ChecksumError, PacketError, StatusError
from firmware_iface.dynamixel.protocol import Packet, PacketDecoder


def frame(text: str) -> bytes:
    return bytes.fromhex(text)


def u32(value: int) -> bytes:
    return struct.pack("<I", value)


# (what the manual's example does, our encoder's output, the manual's bytes)
INSTRUCTION_EXAMPLES = [
    ("ping id 1", lambda: protocol.ping(1), "FF FF FD 00 01 03 00 01 19 4E"),
    ("broadcast ping", lambda: protocol.ping(0xFE), "FF FF FD 00 FE 03 00 01 31 42"),
    ("read present position", lambda: protocol.read(1, 132, 4), "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"),
    ("write goal 512", lambda: protocol.write(1, 116, u32(512)), "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"),
    ("reboot id 1", lambda: protocol.reboot(1), "FF FF FD 00 01 03 00 08 2F 4E"),
    ("sync read ids 1,2", lambda: protocol.sync_read([1, 2], 132, 4),
     "FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA"),
    (
        "sync write goals 150,170",
        lambda: protocol.sync_write(116, 4, {1: u32(150), 2: u32(170)}),
        "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87",
    ),
]

# (manual's status bytes, id, error, params)
STATUS_EXAMPLES = [
    ("FF FF FD 00 01 07 00 55 00 06 04 26 65 5D", 1, 0, bytes([0x06, 0x04, 0x26])),  # ping: model 1030, fw 38
    ("FF FF FD 00 01 08 00 55 00 A6 00 00 00 8C C0", 1, 0, u32(166)),  # present position 166
    ("FF FF FD 00 02 08 00 55 00 1F 08 00 00 BA BE", 2, 0, u32(2079)),  # sync read, id 2
    ("FF FF FD 00 01 04 00 55 00 A1 0C", 1, 0, b""),  # write / reboot acknowledged
]


@pytest.mark.parametrize("name, build, expected", INSTRUCTION_EXAMPLES, ids=[e[0] for e in INSTRUCTION_EXAMPLES])
def test_instruction_packets_match_the_manual(name, build, expected):
    assert build() == frame(expected)


@pytest.mark.parametrize("text", [e[2] for e in INSTRUCTION_EXAMPLES] + [e[0] for e in STATUS_EXAMPLES])
def test_crc_of_every_manual_example(text):
    data = frame(text)
    assert protocol.crc16(data[:-2]) == data[-2] | data[-1] << 8


@pytest.mark.parametrize("text, device_id, error, params", STATUS_EXAMPLES)
def test_status_packets_from_the_manual_decode(text, device_id, error, params):
    decoder = PacketDecoder()
    decoder.feed(frame(text))
    (packet,) = list(decoder)
    status = protocol.decode_status(packet)
    assert (status.id, status.error, status.params) == (device_id, error, params)
    assert protocol.status(device_id, error, params) == frame(text)


def test_crc_table_is_computed_from_the_polynomial():
    # The first entries of ROBOTIS' published table follow from polynomial 0x8005.
    assert protocol._CRC_TABLE[:4] == (0x0000, 0x8005, 0x800F, 0x000A)
    assert protocol.crc16(b"123456789") == 0xFEE8  # CRC-16/BUYPASS check value


def test_stuffing_inserts_fd_and_counts_it_in_the_length():
    packet = protocol.write(1, 116, b"\xff\xff\xfd\x00")
    assert b"\xff\xff\xfd\xfd\x00" in packet
    assert packet[5] | packet[6] << 8 == 1 + 2 + 5 + 2  # instruction, address, stuffed data, crc
    decoder = PacketDecoder()
    decoder.feed(packet)
    assert list(decoder) == [Packet(1, protocol.WRITE, struct.pack("<H", 116) + b"\xff\xff\xfd\x00")]


@given(st.binary(max_size=64))
def test_stuffing_round_trip(payload):
    stuffed = protocol.stuff(payload)
    assert protocol.unstuff(stuffed) == payload
    assert b"\xff\xff\xfd\x00" not in bytes([0x55]) + stuffed


@settings(max_examples=100)
@given(st.integers(0, 0xFC), st.integers(0, 0xFF), st.binary(max_size=40), st.binary(max_size=20))
def test_any_packet_survives_noise_and_any_split(device_id, instruction, params, noise):
    noise = noise.replace(b"\xff", b"")  # noise that cannot start a header
    stream = noise + protocol.encode_packet(device_id, instruction, params) + noise
    decoder = PacketDecoder()
    got = []
    for i in range(0, len(stream), 3):
        decoder.feed(stream[i : i + 3])
        got.extend(decoder)
    assert got == [Packet(device_id, instruction, params)]


def test_corrupted_crc_raises_and_the_next_packet_still_decodes():
    bad = bytearray(protocol.ping(1))
    bad[-1] ^= 0x01
    decoder = PacketDecoder()
    decoder.feed(bytes(bad) + protocol.ping(2))
    with pytest.raises(ChecksumError):
        decoder.next_packet()
    assert decoder.next_packet() == Packet(2, protocol.PING)


def test_impossible_length_is_a_packet_error():
    decoder = PacketDecoder()
    decoder.feed(frame("FF FF FD 00 01 01 00 01") + protocol.ping(3))
    with pytest.raises(PacketError):
        decoder.next_packet()
    assert decoder.next_packet() == Packet(3, protocol.PING)


def test_status_error_byte():
    status = protocol.decode_status(Packet(4, protocol.STATUS, bytes([0x87])))
    assert status.alert and status.error_number == 7
    with pytest.raises(StatusError) as caught:
        status.raise_for_error()
    assert (caught.value.device_id, caught.value.number, caught.value.name) == (4, 7, "access")
    alert_only = protocol.decode_status(Packet(4, protocol.STATUS, bytes([0x80])))
    alert_only.raise_for_error()  # the alert alone is not an instruction error


def test_non_status_packet_is_refused_as_status():
    with pytest.raises(PacketError):
        protocol.decode_status(Packet(1, protocol.PING))
    with pytest.raises(PacketError):
        protocol.decode_status(Packet(1, protocol.STATUS))
