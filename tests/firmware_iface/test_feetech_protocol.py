"""Feetech packets, the checksum, sign-magnitude fields and the streaming decoder."""

from __future__ import annotations

import pytest

from firmware_iface.feetech import protocol
from firmware_iface.feetech.memory_table import STS3215_TABLE, from_sign_magnitude, status_names, to_sign_magnitude
from firmware_iface.feetech.protocol import Packet, PacketDecoder
from firmware_iface.serial_bus.errors import ChecksumError, PacketError


def test_a_ping_and_a_read_as_the_vendor_spells_them():
    # Ping id 1 (the example of the vendor's manual), a read of 2 bytes at address 56, a sync
    # write of two goals: checksums worked by hand.
    assert protocol.ping(1) == bytes.fromhex("ff ff 01 02 01 fb")
    assert protocol.read(1, 56, 2) == bytes.fromhex("ff ff 01 04 02 38 02 be")
    assert protocol.sync_write(42, 2, {1: b"\x00\x08", 2: b"\x00\x08"}) == bytes.fromhex(
        "ff ff fe 0a 83 2a 02 01 00 08 02 00 08 35")


def test_sign_magnitude_fields():
    offset = STS3215_TABLE["homing_offset"]
    assert offset.encode(-100) == (0x800 | 100).to_bytes(2, "little")
    assert offset.decode(offset.encode(-2047)) == -2047
    assert STS3215_TABLE["present_load"].decode((0x400 | 5).to_bytes(2, "little")) == -5
    assert (to_sign_magnitude(-3, 15), from_sign_magnitude(0x8003, 15)) == (0x8003, -3)
    with pytest.raises(ValueError, match="bit 11"):
        offset.encode(2048)
    assert status_names(0b100001) == ("input_voltage", "overload")


def test_the_decoder_finds_frames_in_noise_split_and_after_ff_runs():
    decoder = PacketDecoder()
    frame = protocol.write(3, 40, b"\x01")
    decoder.feed(b"\x00\xff\xff\xff" + frame[:4])
    assert decoder.next_packet() is None
    decoder.feed(frame[4:] + protocol.ping(7))
    assert list(decoder) == [Packet(3, protocol.WRITE, bytes([40, 1])), Packet(7, protocol.PING)]


def test_a_bad_frame_raises_after_dropping_only_its_header():
    decoder = PacketDecoder()
    broken = bytearray(protocol.ping(1))
    broken[-1] ^= 0xFF
    decoder.feed(bytes(broken) + protocol.ping(2))
    with pytest.raises(ChecksumError) as bad:
        decoder.next_packet()
    assert bad.value.device_id == 1
    assert decoder.next_packet() == Packet(2, protocol.PING)
    decoder.feed(b"\xff\xff\x01\x01" + protocol.ping(4))
    with pytest.raises(PacketError, match="length field 1"):
        decoder.next_packet()
    assert decoder.next_packet() == Packet(4, protocol.PING)


def test_packets_that_cannot_be_sent_are_refused():
    with pytest.raises(PacketError, match="invalid id 254"):
        protocol.read(protocol.BROADCAST_ID, 56, 2)
    with pytest.raises(PacketError, match="address 256"):
        protocol.write(1, 256, b"\x00")
    with pytest.raises(PacketError, match="expected 2"):
        protocol.sync_write(42, 2, {1: b"\x00"})
