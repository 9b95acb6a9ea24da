"""Feetech's serial protocol on the wire (STS/SMS series): packets, checksum, a streaming decoder.

Frame: FF FF | ID | LEN | INSTRUCTION or ERROR | PARAMS... | CHECKSUM, where LEN counts the
parameters plus two (the instruction and the checksum) and CHECKSUM is the bitwise NOT of the
low byte of the sum of every byte from ID to the last parameter. The servos answer with the
same frame, an error byte where the instruction was: their status bits (`memory_table.STATUS_BITS`).
Close to Dynamixel's Protocol 1.0; addresses and lengths are one byte each.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from firmware_iface.serial_bus.errors import ChecksumError, PacketError
from firmware_iface.serial_bus.stream import StreamDecoder

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_ID = 0xFD  # 253; 254 is the broadcast id, 255 cannot follow the header

PING, READ, WRITE, REG_WRITE, ACTION, RESET = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
SYNC_READ, SYNC_WRITE = 0x82, 0x83
INSTRUCTION_NAMES: Mapping[int, str] = {
    PING: "ping", READ: "read", WRITE: "write", REG_WRITE: "reg_write", ACTION: "action", RESET: "reset",
    SYNC_READ: "sync_read", SYNC_WRITE: "sync_write",
}
MAX_LENGTH_FIELD = 0xFF  # one byte


def checksum(body: bytes | bytearray) -> int:
    """The checksum of the bytes from the id to the last parameter."""
    return ~sum(body) & 0xFF


@dataclass(frozen=True)
class Packet:
    """One decoded frame: an instruction packet, or a status packet (`instruction` the error byte)."""

    id: int
    instruction: int
    params: bytes = b""

    def encode(self) -> bytes:
        return encode_packet(self.id, self.instruction, self.params)


@dataclass(frozen=True)
class StatusPacket:
    """A servo's reply: its status bits and the returned parameters."""

    id: int
    error: int
    params: bytes = b""

    @property
    def alert(self) -> bool:
        # Every bit of the error byte is a hardware condition; there are no refusal codes.
        return self.error != 0


def encode_packet(device_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A complete frame.

    Raises:
        PacketError: an id that cannot be sent, or more parameters than the length byte holds.
    """
    if not 0 <= device_id <= BROADCAST_ID:
        raise PacketError(f"id {device_id} cannot be sent")
    if len(params) + 2 > MAX_LENGTH_FIELD:
        raise PacketError(f"packet of {len(params) + 2} bytes exceeds {MAX_LENGTH_FIELD}")
    body = bytes([device_id, len(params) + 2, instruction & 0xFF]) + bytes(params)
    return HEADER + body + bytes([checksum(body)])


def _check_id(device_id: int, broadcast_ok: bool = True) -> None:
    if not (0 <= device_id <= MAX_ID or (broadcast_ok and device_id == BROADCAST_ID)):
        raise PacketError(f"invalid id {device_id}")


def _check_byte(what: str, value: int) -> None:
    if not 0 <= value <= 0xFF:
        raise PacketError(f"{what} {value} does not fit one byte")


def ping(device_id: int) -> bytes:
    _check_id(device_id)
    return encode_packet(device_id, PING)


def read(device_id: int, address: int, length: int) -> bytes:
    _check_id(device_id, broadcast_ok=False)
    _check_byte("address", address)
    _check_byte("length", length)
    return encode_packet(device_id, READ, bytes([address, length]))


def write(device_id: int, address: int, data: bytes) -> bytes:
    _check_id(device_id)
    _check_byte("address", address)
    return encode_packet(device_id, WRITE, bytes([address]) + bytes(data))


def reg_write(device_id: int, address: int, data: bytes) -> bytes:
    _check_id(device_id)
    _check_byte("address", address)
    return encode_packet(device_id, REG_WRITE, bytes([address]) + bytes(data))


def action(device_id: int = BROADCAST_ID) -> bytes:
    _check_id(device_id)
    return encode_packet(device_id, ACTION)


def sync_read(ids: Iterable[int], address: int, length: int) -> bytes:
    """Sync Read: each listed servo answers with its own status packet, in the order listed."""
    ids = list(ids)
    for device_id in ids:
        _check_id(device_id, broadcast_ok=False)
    _check_byte("address", address)
    _check_byte("length", length)
    return encode_packet(BROADCAST_ID, SYNC_READ, bytes([address, length, *ids]))


def sync_write(address: int, length: int, data_by_id: Mapping[int, bytes]) -> bytes:
    _check_byte("address", address)
    _check_byte("length", length)
    params = bytearray([address, length])
    for device_id, data in data_by_id.items():
        _check_id(device_id, broadcast_ok=False)
        if len(data) != length:
            raise PacketError(f"sync write to id {device_id}: {len(data)} bytes, expected {length}")
        params += bytes([device_id]) + bytes(data)
    return encode_packet(BROADCAST_ID, SYNC_WRITE, bytes(params))


def status(device_id: int, error: int = 0, params: bytes = b"") -> bytes:
    _check_id(device_id, broadcast_ok=False)
    return encode_packet(device_id, error & 0xFF, params)


def decode_status(packet: Packet) -> StatusPacket:
    """A decoded frame read as a servo's reply (the host sees only replies on its line)."""
    return StatusPacket(packet.id, packet.instruction, packet.params)


class PacketDecoder(StreamDecoder[Packet]):
    """Turns an arbitrary byte stream (noise, split frames, several frames per chunk) into packets.

    As Dynamixel's decoder: `feed()` bytes, then call `next_packet()` until it returns None; a
    bad frame raises `ChecksumError` / `PacketError` after it has been dropped from the buffer
    (only its header, since a corrupted length could swallow the good frame behind it), so every
    call returns or consumes bytes and the decoder cannot hang.
    """

    def next_packet(self) -> Packet | None:
        buf = self._buffer
        start = buf.find(HEADER)
        # A run of FF bytes: the header is the last two before the id.
        while start >= 0 and len(buf) > start + 2 and buf[start + 2] == 0xFF:
            start += 1
        if start < 0:
            del buf[: max(0, len(buf) - 1)]  # keep a possible first header byte
            return None
        del buf[:start]
        if len(buf) < 4:
            return None
        device_id, length = buf[2], buf[3]
        if length < 2:
            del buf[: len(HEADER)]
            raise PacketError(f"length field {length} out of range 2..{MAX_LENGTH_FIELD}")
        end = 4 + length
        if len(buf) < end:
            return None
        frame = bytes(buf[:end])
        expected, received = checksum(frame[2:-1]), frame[-1]
        if expected != received:
            del buf[: len(HEADER)]
            raise ChecksumError(expected, received, device_id)
        del buf[:end]
        return Packet(device_id, frame[4], frame[5:-1])
