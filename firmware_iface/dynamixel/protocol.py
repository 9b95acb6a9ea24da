"""Dynamixel Protocol 2.0 on the wire: CRC-16, byte stuffing, packets and a streaming decoder.

Frame: FF FF FD 00 | ID | LEN_L LEN_H | INSTRUCTION | PARAMS... | CRC_L CRC_H, where LEN counts
instruction, parameters and CRC *after* stuffing, and the CRC covers every byte before it,
also after stuffing (the order ROBOTIS' own SDK uses, so our frames and theirs agree).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from firmware_iface.serial_bus.stream import StreamDecoder

from .errors import ChecksumError, PacketError, StatusError

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC  # 253 and 255 are not ids: 0xFD would collide with the header, 0xFF is reserved

PING, READ, WRITE, REG_WRITE, ACTION, FACTORY_RESET = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
REBOOT, CLEAR, STATUS = 0x08, 0x10, 0x55
SYNC_READ, SYNC_WRITE, FAST_SYNC_READ = 0x82, 0x83, 0x8A
BULK_READ, BULK_WRITE, FAST_BULK_READ = 0x92, 0x93, 0x9A
INSTRUCTION_NAMES: dict[int, str] = {
    PING: "ping", READ: "read", WRITE: "write", REG_WRITE: "reg_write", ACTION: "action",
    FACTORY_RESET: "factory_reset", REBOOT: "reboot", CLEAR: "clear", STATUS: "status",
    SYNC_READ: "sync_read", SYNC_WRITE: "sync_write", FAST_SYNC_READ: "fast_sync_read",
    BULK_READ: "bulk_read", BULK_WRITE: "bulk_write", FAST_BULK_READ: "fast_bulk_read",
}
# Clear's parameters for a multi-turn clear: option 0x01, then the four fixed bytes of the manual.
CLEAR_MULTI_TURN = b"\x01\x44\x58\x4c\x22"

ALERT_BIT = 0x80
# Longest length field we accept. Real servos answer far less; a cap keeps a corrupted length
# from making the decoder wait for tens of kilobytes that will never come.
MAX_LENGTH_FIELD = 1024

_CRC_POLY = 0x8005


def _crc_table() -> tuple[int, ...]:
    # CRC-16/BUYPASS: polynomial 0x8005, not reflected, initial value 0.
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ _CRC_POLY) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray | memoryview, crc: int = 0) -> int:
    """ROBOTIS CRC-16 of `data`, continuing from `crc`."""
    for byte in bytes(data):
        crc = ((crc << 8) ^ _CRC_TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(payload: bytes) -> bytes:
    """Insert FD after every FF FF FD in the payload, so it can never look like a header."""
    out = bytearray()
    for i, byte in enumerate(payload):
        out.append(byte)
        # Look back in the original bytes: a stuffed FD must not start a new match.
        if byte == 0xFD and i >= 2 and payload[i - 2] == 0xFF and payload[i - 1] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(payload: bytes) -> bytes:
    """Undo `stuff`: FF FF FD FD becomes FF FF FD."""
    out = bytearray()
    i = 0
    while i < len(payload):
        out.append(payload[i])
        stuffed = out[-3:] == b"\xff\xff\xfd" and i + 1 < len(payload) and payload[i + 1] == 0xFD
        i += 2 if stuffed else 1
    return bytes(out)


@dataclass(frozen=True)
class Packet:
    """One decoded frame, parameters already unstuffed; `frame` the bytes as they came (a fast
    read's reply is not stuffed, so it is read from these)."""

    id: int
    instruction: int
    params: bytes = b""
    frame: bytes = field(default=b"", compare=False, repr=False)

    def encode(self) -> bytes:
        return encode_packet(self.id, self.instruction, self.params)


@dataclass(frozen=True)
class StatusPacket:
    """A status packet (instruction 0x55): the error byte and the returned parameters."""

    id: int
    error: int
    params: bytes = b""

    @property
    def alert(self) -> bool:
        return bool(self.error & ALERT_BIT)

    @property
    def error_number(self) -> int:
        return self.error & 0x7F

    def raise_for_error(self) -> None:
        if self.error_number:
            raise StatusError(self.id, self.error_number, self.alert)


def encode_packet(device_id: int, instruction: int, params: bytes = b"") -> bytes:
    """Build a complete frame: stuff, set the length, append the CRC."""
    if not 0 <= device_id <= 0xFF or device_id in (0xFD, 0xFF):
        raise PacketError(f"id {device_id} cannot be sent")
    body = stuff(bytes([instruction]) + bytes(params))
    if len(body) + 2 > MAX_LENGTH_FIELD:
        raise PacketError(f"packet of {len(body) + 2} bytes exceeds {MAX_LENGTH_FIELD}")
    frame = HEADER + struct.pack("<BH", device_id, len(body) + 2) + body
    return frame + struct.pack("<H", crc16(frame))


# --- instruction packets --------------------------------------------------------------------


def _check_id(device_id: int, broadcast_ok: bool = True) -> None:
    if not (0 <= device_id <= MAX_ID or (broadcast_ok and device_id == BROADCAST_ID)):
        raise PacketError(f"invalid id {device_id}")


def ping(device_id: int) -> bytes:
    _check_id(device_id)
    return encode_packet(device_id, PING)


def read(device_id: int, address: int, length: int) -> bytes:
    _check_id(device_id, broadcast_ok=False)
    return encode_packet(device_id, READ, struct.pack("<HH", address, length))


def write(device_id: int, address: int, data: bytes) -> bytes:
    _check_id(device_id)
    return encode_packet(device_id, WRITE, struct.pack("<H", address) + bytes(data))


def reg_write(device_id: int, address: int, data: bytes) -> bytes:
    _check_id(device_id)
    return encode_packet(device_id, REG_WRITE, struct.pack("<H", address) + bytes(data))


def action(device_id: int = BROADCAST_ID) -> bytes:
    _check_id(device_id)
    return encode_packet(device_id, ACTION)


def factory_reset(device_id: int, option: int = 0xFF) -> bytes:
    """0xFF resets everything, 0x01 all but the id, 0x02 all but the id and the baud rate."""
    _check_id(device_id)
    return encode_packet(device_id, FACTORY_RESET, bytes([option & 0xFF]))


def reboot(device_id: int) -> bytes:
    _check_id(device_id)
    return encode_packet(device_id, REBOOT)


def clear_multi_turn(device_id: int) -> bytes:
    _check_id(device_id)
    return encode_packet(device_id, CLEAR, CLEAR_MULTI_TURN)


def sync_read(ids: Iterable[int], address: int, length: int, *, fast: bool = False) -> bytes:
    """Sync Read, or Fast Sync Read (one status packet for the whole chain) when `fast`."""
    ids = list(ids)
    for device_id in ids:
        _check_id(device_id, broadcast_ok=False)
    instruction = FAST_SYNC_READ if fast else SYNC_READ
    return encode_packet(BROADCAST_ID, instruction, struct.pack("<HH", address, length) + bytes(ids))


def bulk_read(items: Iterable[tuple[int, int, int]], *, fast: bool = False) -> bytes:
    """Bulk Read of (id, address, length) per servo, or Fast Bulk Read when `fast`."""
    params = bytearray()
    for device_id, address, length in items:
        _check_id(device_id, broadcast_ok=False)
        params += struct.pack("<BHH", device_id, address, length)
    return encode_packet(BROADCAST_ID, FAST_BULK_READ if fast else BULK_READ, bytes(params))


def bulk_write(items: Iterable[tuple[int, int, bytes]]) -> bytes:
    """Bulk Write of (id, address, data) per servo."""
    params = bytearray()
    for device_id, address, data in items:
        _check_id(device_id, broadcast_ok=False)
        params += struct.pack("<BHH", device_id, address, len(data)) + bytes(data)
    return encode_packet(BROADCAST_ID, BULK_WRITE, bytes(params))


def sync_write(address: int, length: int, data_by_id: Mapping[int, bytes]) -> bytes:
    params = bytearray(struct.pack("<HH", address, length))
    for device_id, data in data_by_id.items():
        _check_id(device_id, broadcast_ok=False)
        if len(data) != length:
            raise PacketError(f"sync write to id {device_id}: {len(data)} bytes, expected {length}")
        params += bytes([device_id]) + bytes(data)
    return encode_packet(BROADCAST_ID, SYNC_WRITE, bytes(params))


def status(device_id: int, error: int = 0, params: bytes = b"") -> bytes:
    _check_id(device_id, broadcast_ok=False)
    return encode_packet(device_id, STATUS, bytes([error & 0xFF]) + bytes(params))


def fast_status(slots: Iterable[StatusPacket]) -> bytes:
    """The one status packet a fast sync or bulk read gets from the whole chain: after the
    header (id 0xFE), for each servo its error, id, data and a CRC of every byte before it, so
    the last servo's CRC is the packet's. Not stuffed: a reader finds each servo by position."""
    slots = list(slots)
    length = 1 + sum(len(slot.params) + 4 for slot in slots)
    if not slots or length > MAX_LENGTH_FIELD:
        raise PacketError(f"a fast read reply needs 1..{MAX_LENGTH_FIELD} bytes of slots, got {length}")
    frame = bytearray(HEADER + struct.pack("<BHB", BROADCAST_ID, length, STATUS))
    for slot in slots:
        frame += bytes([slot.error & 0xFF, slot.id]) + slot.params
        frame += struct.pack("<H", crc16(frame))
    return bytes(frame)


def decode_fast_status(packet: Packet, lengths: Mapping[int, int]) -> list[StatusPacket]:
    """The servos' slots in a fast read's reply, `lengths` giving each listed id's data length
    in the order the servos answer; `PacketError` / `ChecksumError` when the slots do not fit."""
    frame = packet.frame
    if packet.id != BROADCAST_ID or packet.instruction != STATUS or len(frame) < 11:
        raise PacketError(f"not a fast read reply: id {packet.id}, instruction 0x{packet.instruction:02X}")
    slots, at = [], 8
    for device_id, length in lengths.items():
        end = at + 2 + length + 2
        if end > len(frame):
            raise PacketError(f"fast read reply of {len(frame)} bytes ends before the slot of id {device_id}")
        if frame[at + 1] != device_id:
            raise PacketError(f"fast read reply has id {frame[at + 1]} where id {device_id} belongs")
        expected, received = crc16(frame[: end - 2]), frame[end - 2] | (frame[end - 1] << 8)
        if expected != received:
            raise ChecksumError(expected, received)
        slots.append(StatusPacket(device_id, frame[at], bytes(frame[at + 2 : end - 2])))
        at = end
    if at != len(frame):
        raise PacketError(f"fast read reply of {len(frame)} bytes, {len(frame) - at} past the last slot")
    return slots


def decode_status(packet: Packet) -> StatusPacket:
    """Interpret a decoded frame as a status packet; `PacketError` if it is not one."""
    if packet.instruction != STATUS:
        raise PacketError(f"expected a status packet, got instruction 0x{packet.instruction:02X}")
    if not packet.params:
        raise PacketError(f"status packet from id {packet.id} has no error byte")
    return StatusPacket(packet.id, packet.params[0], packet.params[1:])


# --- streaming decoder ----------------------------------------------------------------------


class PacketDecoder(StreamDecoder[Packet]):
    """Turns an arbitrary byte stream (noise, split frames, several frames per chunk) into packets.

    `feed()` bytes, then call `next_packet()` until it returns None (more bytes needed), or
    iterate. A bad frame raises `ChecksumError` / `PacketError` *after* it has been dropped from
    the buffer, so the caller may simply go on: every call either returns or consumes bytes,
    which is why the decoder cannot hang. Only the header is dropped from a bad frame, because a
    corrupted length could otherwise swallow the good frame behind it.
    """

    def next_packet(self) -> Packet | None:
        buf = self._buffer
        start = buf.find(HEADER)
        if start < 0:
            # Keep a possible partial header at the end; the rest is noise.
            del buf[: max(0, len(buf) - (len(HEADER) - 1))]
            return None
        del buf[:start]
        if len(buf) < 7:
            return None
        device_id = buf[4]
        length = buf[5] | (buf[6] << 8)
        if length < 3 or length > MAX_LENGTH_FIELD:
            del buf[: len(HEADER)]
            raise PacketError(f"length field {length} out of range 3..{MAX_LENGTH_FIELD}")
        end = 7 + length
        if len(buf) < end:
            return None
        frame = bytes(buf[:end])
        expected, received = crc16(frame[:-2]), frame[-2] | (frame[-1] << 8)
        if expected != received:
            del buf[: len(HEADER)]
            raise ChecksumError(expected, received, device_id)
        del buf[:end]
        if device_id in (0xFD, 0xFF):
            raise PacketError(f"invalid id 0x{device_id:02X} in a frame with a valid CRC")
        body = unstuff(frame[7:-2])
        return Packet(device_id, body[0], body[1:], frame)
