"""A Protocol 2.0 client over pyserial: one request, its status packet(s), retries counted.

Ports are opened with `serial.serial_for_url`, so a stable `/dev/serial/by-id/...` path, a
`socket://host:port` bridge, `rfc2217://` or `loop://` all work. The control cycle is meant
to be one `sync_write` (goals for every servo) plus one `fast_sync_read` (positions of every
servo in one status packet) where the firmware has it, `sync_read` (one status packet per servo)
where it does not.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import ClassVar, Unpack

from firmware_iface.serial_bus.transaction import BusClient, ClientOptions, ClientStats, Pending

from . import protocol
from .control_table import OPERATING_MODES, Register, hardware_error_names
from .errors import DynamixelError, HardwareAlert, PacketError, StatusError, TransientError
from .models import XM430_W350, ModelSpec
from .protocol import Packet, PacketDecoder, StatusPacket

__all__ = ["ClientStats", "DynamixelClient", "PingResult"]


@dataclass(frozen=True)
class PingResult:
    id: int
    model_number: int
    firmware_version: int


class DynamixelClient(BusClient[ModelSpec]):
    """Talks Protocol 2.0 to a chain of servos on one serial port (the request/retry engine,
    its class knobs `timeout_s` / `retries` and per-call `retries=` are `BusClient`'s).

    Registers are named by each servo's own control table: `spec` until `use_model` says
    which model a servo is (its ping's model number names it), so a chain may mix models."""

    baudrate: ClassVar[int] = 57600
    refusals: ClassVar[tuple[type[DynamixelError], ...]] = (StatusError,)
    has_fast_sync_read: ClassVar[bool] = True

    decoder = PacketDecoder
    default_spec = XM430_W350

    def __init__(self, url: str, **options: Unpack[ClientOptions]) -> None:
        """`BusClient`'s arguments; a servo's model is `spec` until its ping names another."""
        self.models: dict[int, ModelSpec] = {}  # by servo id, once known; `spec` for the others
        super().__init__(url, **options)

    # --- instructions ------------------------------------------------------------------------

    def ping(self, device_id: int, *, retries: int | None = None) -> PingResult:
        reply = self._request(protocol.ping(device_id), [device_id], 3, retries=retries)[device_id]
        model_number, firmware = struct.unpack("<HB", reply.params)
        return PingResult(device_id, model_number, firmware)

    def broadcast_ping(self) -> dict[int, PingResult]:
        """Every servo on the line, by id: each answers in turn, so wait the whole timeout."""
        self.stats.requests += 1
        self._send(protocol.ping(protocol.BROADCAST_ID))
        found: dict[int, PingResult] = {}
        deadline = time.monotonic() + self.timeout_s
        while (remaining := deadline - time.monotonic()) > 0:
            self._port.timeout = remaining
            self._decoder.feed(self._port.read(max(1, self._port.in_waiting)))
            try:
                for packet in self._decoder:
                    reply = protocol.decode_status(packet) if packet.instruction == protocol.STATUS else None
                    if reply is not None and len(reply.params) == 3:
                        model_number, firmware = struct.unpack("<HB", reply.params)
                        found[reply.id] = PingResult(reply.id, model_number, firmware)
            except TransientError as error:
                self.stats.count(error)  # one garbled answer must not hide the others
        return dict(sorted(found.items()))

    def read(self, device_id: int, address: int, length: int, *, allow_alert: bool = False,
             retries: int | None = None) -> bytes:
        packet = protocol.read(device_id, address, length)
        return self._request(packet, [device_id], length, allow_alert=allow_alert, retries=retries)[device_id].params

    def write(self, device_id: int, address: int, data: bytes, *, retries: int | None = None) -> None:
        self._request(protocol.write(device_id, address, data), [device_id], None, retries=retries)

    def reboot(self, device_id: int) -> None:
        # A reboot is how a servo's hardware error is cleared, so its reply may carry the alert.
        self._request(protocol.reboot(device_id), [device_id], None, allow_alert=True)

    def sync_write(self, address: int, length: int, data_by_id: Mapping[int, bytes]) -> None:
        # Broadcast: no servo answers, so there is nothing to wait for or retry.
        self.stats.requests += 1
        self._send(protocol.sync_write(address, length, data_by_id))

    def sync_read(self, ids: Iterable[int], address: int, length: int, *,
                  retries: int | None = None) -> dict[int, bytes]:
        ids = list(ids)
        replies = self._request(protocol.sync_read(ids, address, length), ids, length, in_order=True,
                                retries=retries)
        return {device_id: replies[device_id].params for device_id in ids}

    def fast_sync_read(self, ids: Iterable[int], address: int, length: int, *,
                       retries: int | None = None) -> dict[int, bytes]:
        """Fast Sync Read (0x8A): the same data as `sync_read`, in one status packet for the
        whole chain. Firmware without it answers an instruction error (`StatusError`, not
        retried) or nothing (`ResponseTimeout`)."""
        ids = list(ids)
        replies = self._request(protocol.sync_read(ids, address, length, fast=True), ids, length, fast=True,
                                retries=retries)
        return {device_id: replies[device_id].params for device_id in ids}

    # --- registers by name -------------------------------------------------------------------

    def use_model(self, device_id: int, spec: ModelSpec) -> None:
        """Name servo `device_id`'s registers by `spec`'s table from now on."""
        self.models[device_id] = spec

    def spec_for(self, device_id: int) -> ModelSpec:
        return self.models.get(device_id, self.spec)

    def register(self, device_id: int, name: str) -> Register:
        """Item `name` of servo `device_id`'s table. Raises DynamixelError when its model has
        no such item (an XL430-W250 has no current_limit)."""
        spec = self.spec_for(device_id)
        try:
            return spec.table[name]
        except KeyError:
            raise DynamixelError(f"servo id {device_id} ({spec.name}) has no item {name} in its control table") \
                from None

    def _common_register(self, name: str, ids: Iterable[int]) -> Register:
        """The item one sync instruction reads or writes on every servo of `ids`: at the same
        address and size on each, or the instruction cannot serve them all (DynamixelError)."""
        regs = {i: self.register(i, name) for i in ids}
        places = {(r.address, r.size) for r in regs.values()}
        if len(places) > 1:
            where = ", ".join(f"id {i}: {r.address}/{r.size}" for i, r in regs.items())
            raise DynamixelError(f"{name} is not at one address and size on every servo ({where})")
        return next(iter(regs.values())) if regs else self.spec.table[name]

    def read_register(self, device_id: int, name: str, *, retries: int | None = None) -> int:
        reg = self.register(device_id, name)
        try:
            return reg.decode(self.read(device_id, reg.address, reg.size, retries=retries))
        except StatusError as error:
            raise error.during(f"read {name} (address {reg.address})") from None

    def write_register(self, device_id: int, name: str, value: int, *, retries: int | None = None) -> None:
        reg = self.register(device_id, name)
        try:
            self.write(device_id, reg.address, reg.encode(value), retries=retries)
        except StatusError as error:
            why = reg.why_refused(error.number)
            what = f"write {name} (address {reg.address}) = {value}"
            raise error.during(f"{what}: {why}" if why else what) from None

    def sync_read_register(self, name: str, ids: Iterable[int], *, fast: bool = False,
                           retries: int | None = None) -> dict[int, int]:
        """One register of every servo in `ids`, by Fast Sync Read when `fast`."""
        ids = list(ids)
        reg = self._common_register(name, ids)
        read = self.fast_sync_read if fast else self.sync_read
        raw = read(ids, reg.address, reg.size, retries=retries)
        return {device_id: reg.decode(data) for device_id, data in raw.items()}

    def sync_write_register(self, name: str, values: Mapping[int, int]) -> None:
        reg = self._common_register(name, values)
        self.sync_write(reg.address, reg.size, {i: reg.encode(v) for i, v in values.items()})

    # --- helpers -----------------------------------------------------------------------------

    def set_torque(self, device_id: int, enabled: bool, *, retries: int | None = None) -> None:
        self.write_register(device_id, "torque_enable", int(enabled), retries=retries)

    def set_position_mode(self, device_id: int) -> None:
        """Position control mode (EEPROM: the servo refuses it while torque is on)."""
        self.write_register(device_id, "operating_mode", OPERATING_MODES["position"])

    def write_position_limits(self, device_id: int, min_ticks: int, max_ticks: int) -> None:
        """Write the calibrated limits into the servo's own limit registers and read them back.

        This is the second safety layer: whatever the host sends, the servo itself will not
        move outside [min_ticks, max_ticks]. EEPROM, so torque must be off.
        """
        ticks_per_rev = self.spec_for(device_id).ticks_per_rev
        if not 0 <= min_ticks <= max_ticks < ticks_per_rev:
            raise ValueError(f"position limits [{min_ticks}, {max_ticks}] outside 0..{ticks_per_rev - 1}")
        self.write_register(device_id, "min_position_limit", min_ticks)
        self.write_register(device_id, "max_position_limit", max_ticks)
        got = (self.read_register(device_id, "min_position_limit"), self.read_register(device_id, "max_position_limit"))
        if got != (min_ticks, max_ticks):
            raise DynamixelError(f"servo id {device_id} kept position limits {got}, asked {(min_ticks, max_ticks)}")

    def read_hardware_error(self, device_id: int) -> tuple[int, tuple[str, ...]]:
        """Hardware Error Status as (bits, names), readable while the alert is raised."""
        reg = self.register(device_id, "hardware_error_status")
        bits = reg.decode(self.read(device_id, reg.address, reg.size, allow_alert=True))
        return bits, hardware_error_names(bits)

    # --- the transaction ---------------------------------------------------------------------

    def _raise_alert(self, reply: StatusPacket) -> None:
        device_id = reply.id
        try:
            bits, names = self.read_hardware_error(device_id)
        except DynamixelError:
            raise HardwareAlert(device_id) from None
        raise HardwareAlert(device_id, bits, names)

    def _accept(self, packet: Packet, pending: Pending) -> None:
        if packet.instruction != protocol.STATUS:
            return  # another device's traffic, or an echo on a half-duplex adapter
        if pending.fast and packet.id == protocol.BROADCAST_ID and pending.length is not None:
            for slot in protocol.decode_fast_status(packet, dict.fromkeys(pending.ids, pending.length)):
                slot.raise_for_error()
                pending.replies[slot.id] = slot
            return
        if packet.id not in pending.ids:
            return
        reply = protocol.decode_status(packet)
        reply.raise_for_error()
        if pending.length is not None and len(reply.params) != pending.length:
            raise PacketError(f"id {packet.id} returned {len(reply.params)} bytes, expected {pending.length}")
        pending.replies[packet.id] = reply
