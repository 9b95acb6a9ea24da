"""The typed errors of a serial servo bus: the only exceptions its decoders and clients raise.

A small hierarchy so callers can choose how wide to catch: `BusError` for everything,
`TransientError` for what a retry may cure (a lost or mangled reply), `HardwareAlert` for a
servo reporting a hardware condition. Each protocol adds what only it has (Dynamixel's
`StatusError`, the number of an instruction the servo refused).
"""

from __future__ import annotations


class BusError(Exception):
    """Base of every error of a serial servo bus."""


class TransientError(BusError):
    """A failure of the line rather than of the servo; the clients retry these."""


class PacketError(TransientError):
    """Bytes that do not make a valid packet (bad length, id or parameters)."""


class ChecksumError(PacketError):
    """A frame whose checksum (CRC-16 on Dynamixel 2.0, a byte on Feetech) does not match."""

    def __init__(self, expected: int, received: int, device_id: int | None = None) -> None:
        self.expected, self.received, self.device_id = expected, received, device_id
        who = "" if device_id is None else f" in a frame for id {device_id}"
        super().__init__(f"checksum mismatch{who}: computed 0x{expected:04X}, frame carries 0x{received:04X}")


class ResponseTimeout(TransientError, TimeoutError):
    """No complete status packet arrived in time. Also a builtin `TimeoutError`."""

    def __init__(self, device_id: int | None, timeout_s: float, what: str = "status packet") -> None:
        self.device_id, self.timeout_s = device_id, timeout_s
        who = "broadcast" if device_id is None else f"id {device_id}"
        super().__init__(f"no {what} from {who} within {timeout_s * 1000:.0f} ms")


class ReplySkipped(ResponseTimeout):
    """A later servo of a sync read answered first, so this one's reply is lost: servos answer
    a sync read one after the other in the order listed, and a half-duplex line carries their
    replies in that order. Raised once the last listed servo has answered, instead of waiting
    out the timeout."""

    def __init__(self, device_ids: list[int], answered_id: int, timeout_s: float) -> None:
        self.device_id = device_ids[0] if len(device_ids) == 1 else None
        self.skipped, self.answered_id, self.timeout_s = tuple(device_ids), answered_id, timeout_s
        TransientError.__init__(
            self, f"no status packet from id {', '.join(map(str, device_ids))} before the one of "
                  f"id {answered_id}, listed after it in the sync read")


class HardwareAlert(BusError):
    """The servo reports a hardware condition (Dynamixel's alert bit, a Feetech status bit).

    `hardware_error` holds the servo's error bits when the client knows them, `names` their names.
    """

    def __init__(self, device_id: int, hardware_error: int | None = None, names: tuple[str, ...] = ()) -> None:
        self.device_id, self.hardware_error, self.names = device_id, hardware_error, names
        detail = f": {', '.join(names)}" if names else ""
        super().__init__(f"servo id {device_id} raised a hardware alert{detail}")
