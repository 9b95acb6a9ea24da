"""The typed errors of the Dynamixel layer: the serial buses' shared hierarchy
(`firmware_iface.serial_bus.errors`; `DynamixelError` is its base) and `StatusError`, what the
servo itself refused, with its Protocol 2.0 error number and id.
"""

from __future__ import annotations

from firmware_iface.serial_bus.errors import (
    BusError,
    ChecksumError,
    HardwareAlert,
    PacketError,
    ReplySkipped,
    ResponseTimeout,
    TransientError,
)

DynamixelError = BusError  # one hierarchy for every serial bus, so the arm catches them alike

__all__ = [
    "ACCESS", "CRC_ERROR", "DATA_LENGTH", "DATA_LIMIT", "DATA_RANGE", "INSTRUCTION_ERROR", "OK", "RESULT_FAIL",
    "STATUS_ERROR_NAMES", "ChecksumError", "DynamixelError", "HardwareAlert", "PacketError", "ReplySkipped",
    "ResponseTimeout", "StatusError", "TransientError",
]

# Protocol 2.0 status error numbers (the low 7 bits of the status packet's error byte), as the
# ROBOTIS e-manual numbers them; the alert bit 0x80 rides beside them (`protocol.ALERT_BIT`).
OK, RESULT_FAIL, INSTRUCTION_ERROR, CRC_ERROR, DATA_RANGE, DATA_LENGTH, DATA_LIMIT, ACCESS = range(8)
STATUS_ERROR_NAMES: dict[int, str] = {
    1: "result_fail",
    2: "instruction",
    3: "crc",
    4: "data_range",
    5: "data_length",
    6: "data_limit",
    7: "access",
}


class StatusError(DynamixelError):
    """The servo answered, and its status packet reports an error number (1-7)."""

    def __init__(self, device_id: int, number: int, alert: bool = False, during: str = "") -> None:
        self.device_id, self.number, self.alert = device_id, number, alert
        self.name = STATUS_ERROR_NAMES.get(number, f"unknown_{number}")
        where = f" to {during}" if during else ""
        super().__init__(f"servo id {device_id} reported error {number} ({self.name}){where}")

    def during(self, what: str) -> StatusError:
        """The same refusal, saying which request it answered (a register and its value)."""
        return StatusError(self.device_id, self.number, self.alert, what)

    @property
    def transient(self) -> bool:
        # The servo saw a corrupted instruction: the line, not the request, was at fault.
        return self.number == 3
