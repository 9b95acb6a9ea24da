"""What every serial bus's packet decoder shares: a byte buffer fed in chunks of any size and
read back as packets, which each protocol frames its own way (`next_packet`)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from typing import Generic, TypeVar

PacketT = TypeVar("PacketT")


class StreamDecoder(ABC, Generic[PacketT]):
    """`feed()` bytes, then take packets with `next_packet()` (None: more bytes needed) or by
    iterating; a protocol's `next_packet` consumes bytes on every call, so a stream of noise
    cannot hang a reader."""

    def __init__(self) -> None:
        self._buffer = bytearray()

    def feed(self, data: bytes) -> None:
        self._buffer += data

    def clear(self) -> None:
        self._buffer.clear()

    @property
    def pending(self) -> int:
        """Bytes fed and not yet framed into a packet or dropped."""
        return len(self._buffer)

    def __iter__(self) -> Iterator[PacketT]:
        while (packet := self.next_packet()) is not None:
            yield packet

    @abstractmethod
    def next_packet(self) -> PacketT | None:
        """The next whole packet in the buffer, or None until more bytes come. Raises the
        protocol's framing errors for a bad frame, after dropping it from the buffer."""
