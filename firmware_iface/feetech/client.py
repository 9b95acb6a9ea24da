"""A Feetech STS client over pyserial: one request, its status packet(s), retries counted.

The request/retry engine is the serial buses' (`serial_bus.transaction.BusClient`), as on the
Dynamixel client. Feetech's status byte holds only the servo's hardware status bits, so a
reply with any bit set is a `HardwareAlert` (names from the bits) and nothing is a refusal:
the servo does not say when it ignored a write (a value outside its range, a read-only field),
which is why `write_register` checks the range first and the EEPROM writes read back.
The control cycle is one `sync_write` of the goals plus one `sync_read` of the positions.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import ClassVar

from firmware_iface.serial_bus.errors import BusError, HardwareAlert, PacketError
from firmware_iface.serial_bus.transaction import BusClient, Pending

from . import protocol
from .memory_table import LOCKED, POSITION_MODE, STS3215, UNLOCKED, ModelSpec, status_names
from .protocol import Packet, PacketDecoder, StatusPacket

__all__ = ["FeetechClient", "PingResult"]


@dataclass(frozen=True)
class PingResult:
    id: int
    model_number: int
    firmware_version: int  # major * 256 + minor, as the table keeps them


class FeetechClient(BusClient[ModelSpec]):
    """Talks to a chain of Feetech STS servos on one serial port (1 Mbit/s by default, the
    servos' factory rate)."""

    baudrate: ClassVar[int] = 1_000_000
    has_fast_sync_read: ClassVar[bool] = False

    decoder = PacketDecoder
    default_spec = STS3215

    # --- instructions ------------------------------------------------------------------------

    def ping(self, device_id: int, *, retries: int | None = None) -> PingResult:
        """Ping, then the model number and firmware version (a ping's reply carries neither).

        Raises:
            ResponseTimeout: no reply after the retries. HardwareAlert: a status bit is set.
        """
        self._request(protocol.ping(device_id), [device_id], 0, retries=retries, allow_alert=True)
        table = self.spec.table
        first, last = table["firmware_major"], table["model_number"]
        data = self.read(device_id, first.address, last.end - first.address, retries=retries, allow_alert=True)
        model = last.decode(data[last.address - first.address :])
        return PingResult(device_id, model, data[0] << 8 | data[table["firmware_minor"].address - first.address])

    def read(self, device_id: int, address: int, length: int, *, allow_alert: bool = False,
             retries: int | None = None) -> bytes:
        packet = protocol.read(device_id, address, length)
        reply = self._request(packet, [device_id], length, allow_alert=allow_alert, retries=retries)[device_id]
        return bytes(reply.params)

    def write(self, device_id: int, address: int, data: bytes, *, retries: int | None = None) -> None:
        self._request(protocol.write(device_id, address, data), [device_id], 0, retries=retries)

    def reg_write(self, device_id: int, address: int, data: bytes, *, retries: int | None = None) -> None:
        """Reg Write: held by the servo until an Action."""
        self._request(protocol.reg_write(device_id, address, data), [device_id], 0, retries=retries)

    def action(self) -> None:
        """Action, broadcast: every servo applies its registered write; none answers."""
        self.stats.requests += 1
        self._send(protocol.action())

    def sync_write(self, address: int, length: int, data_by_id: Mapping[int, bytes]) -> None:
        # Broadcast: no servo answers, so there is nothing to wait for or retry.
        self.stats.requests += 1
        self._send(protocol.sync_write(address, length, data_by_id))

    def sync_read(self, ids: Iterable[int], address: int, length: int, *,
                  retries: int | None = None) -> dict[int, bytes]:
        ids = list(ids)
        replies = self._request(protocol.sync_read(ids, address, length), ids, length, in_order=True,
                                retries=retries)
        return {device_id: bytes(replies[device_id].params) for device_id in ids}

    # --- fields by name ----------------------------------------------------------------------

    def read_register(self, device_id: int, name: str, *, retries: int | None = None) -> int:
        reg = self.spec.table[name]
        return reg.decode(self.read(device_id, reg.address, reg.size, retries=retries))

    def write_register(self, device_id: int, name: str, value: int, *, retries: int | None = None) -> None:
        """Write one field by name.

        Raises:
            ValueError: read-only, or `value` outside the vendor's range (the servo would keep
                its old value without saying so, so the write is not sent).
        """
        reg = self.spec.table[name]
        if reg.access == "R" or not reg.allows(value):
            raise ValueError(f"servo id {device_id}: {name} (address {reg.address}) = {value} not written; "
                             f"allowed {reg.allowed()}")
        self.write(device_id, reg.address, reg.encode(value), retries=retries)

    def write_eeprom(self, device_id: int, values: Mapping[str, int]) -> None:
        """EEPROM fields written to stay through a power cycle: Lock opened (0), the writes,
        Lock closed (1) again, then each read back.

        Raises:
            BusError: a field read back other than written (naming it).
        """
        self.write_register(device_id, "lock", UNLOCKED)
        try:
            for name, value in values.items():
                self.write_register(device_id, name, value)
        finally:
            self.write_register(device_id, "lock", LOCKED)
        for name, value in values.items():
            got = self.read_register(device_id, name)
            if got != value:
                raise BusError(f"servo id {device_id} kept {name} = {got}, asked {value}")

    def sync_read_register(self, name: str, ids: Iterable[int], *, fast: bool = False,
                           retries: int | None = None) -> dict[int, int]:
        """One field of every servo in `ids` (`fast` is accepted for the arm's sake: Feetech
        has no fast sync read, so it is a plain sync read either way)."""
        reg = self.spec.table[name]
        raw = self.sync_read(ids, reg.address, reg.size, retries=retries)
        return {device_id: reg.decode(data) for device_id, data in raw.items()}

    def sync_write_register(self, name: str, values: Mapping[int, int]) -> None:
        reg = self.spec.table[name]
        self.sync_write(reg.address, reg.size, {i: reg.encode(v) for i, v in values.items()})

    # --- helpers -----------------------------------------------------------------------------

    def set_torque(self, device_id: int, enabled: bool, *, retries: int | None = None) -> None:
        self.write_register(device_id, "torque_enable", int(enabled), retries=retries)

    def set_position_mode(self, device_id: int) -> None:
        """Position servo mode (mode 0), kept through a power cycle."""
        if self.read_register(device_id, "mode") != POSITION_MODE:
            self.write_eeprom(device_id, {"mode": POSITION_MODE})

    def write_position_limits(self, device_id: int, min_ticks: int, max_ticks: int) -> None:
        """Write the calibrated limits into the servo's angle limits (EEPROM, saved) and read
        them back: the servo itself then never moves outside [min_ticks, max_ticks].

        Raises:
            ValueError: limits outside one turn. BusError: the servo kept other limits.
        """
        if not 0 <= min_ticks < max_ticks < self.spec.ticks_per_rev:
            raise ValueError(f"position limits [{min_ticks}, {max_ticks}] outside 0..{self.spec.ticks_per_rev - 1}")
        self.write_eeprom(device_id, {"min_angle_limit": min_ticks, "max_angle_limit": max_ticks})

    def read_hardware_error(self, device_id: int) -> tuple[int, tuple[str, ...]]:
        """The status field (address 65) as (bits, names), readable while a bit is set."""
        reg = self.spec.table["status"]
        bits = reg.decode(self.read(device_id, reg.address, reg.size, allow_alert=True))
        return bits, status_names(bits)

    # --- the protocol's side of the transaction ----------------------------------------------

    def _raise_alert(self, reply: StatusPacket) -> None:
        raise HardwareAlert(reply.id, reply.error, status_names(reply.error))

    def _accept(self, packet: Packet, pending: Pending) -> None:
        if packet.id not in pending.ids:
            return  # another device's traffic, or an echo on a half-duplex adapter
        reply = protocol.decode_status(packet)
        if pending.length is not None and len(reply.params) != pending.length:
            raise PacketError(f"id {packet.id} returned {len(reply.params)} bytes, expected {pending.length}")
        pending.replies[packet.id] = reply
