"""The arm on a chain of Feetech STS servos (the STS3215): `ServoChainArm` with our Feetech
client and the STS homing offset ("position correction", address 31, sign-magnitude with its
sign in bit 11, -2047..2047 ticks), which the firmware subtracts: Present Position =
(encoder - offset) mod 4096. EEPROM writes go through the Lock field so they stay through a
power cycle. See `hal.lab.servo_chain_arm` for the arm itself.
"""

from __future__ import annotations

from typing import Any, ClassVar

from firmware_iface.feetech import STS3215, FeetechClient
from firmware_iface.feetech.memory_table import status_names
from hal.lab.servo_chain_arm import ServoChainArm

__all__ = ["HOMING_OFFSET_WHERE", "FeetechArm"]

HOMING_OFFSET_WHERE = "homing offset (address 31)"


class FeetechArm(ServoChainArm):
    """J1, J2 and four held joints on six Feetech STS3215 servos (position servo mode)."""

    family: ClassVar[str] = "feetech"
    section: ClassVar[str] = "feetech"
    default_model: ClassVar[Any] = STS3215
    homing_offset_where: ClassVar[str] = HOMING_OFFSET_WHERE

    def _make_client(self, url: str, **kwargs: Any) -> FeetechClient:
        return FeetechClient(url, **kwargs)

    def _homing_offset(self, present: int, old_offset: int, target: int) -> tuple[int, int]:
        ticks = self.model.ticks_per_rev
        raw = (present + old_offset) % ticks
        # The shortest way round: present positions wrap at one turn.
        return raw, (raw - target + ticks // 2) % ticks - ticks // 2

    def _offset_refused(self, device_id: int, offset: int) -> str | None:
        field = self.model.table["homing_offset"]
        return None if field.allows(offset) else field.allowed()

    def _write_homing_offset(self, client: Any, device_id: int, offset: int) -> None:
        client.write_eeprom(device_id, {"homing_offset": offset})

    def _hardware_error_names(self, bits: int) -> tuple[str, ...]:
        return status_names(bits)
