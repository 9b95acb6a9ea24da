"""The arm on a chain of Dynamixel Protocol 2.0 servos (X series): `ServoChainArm` with
ROBOTIS' client, the XM430-W350, and the Homing Offset register (address 20, two's complement,
Present Position = encoder + Homing Offset). See `hal.lab.servo_chain_arm` for the arm itself.
"""

from __future__ import annotations

from typing import Any, ClassVar

from firmware_iface.dynamixel import XM430_W350, DynamixelClient, StatusError
from firmware_iface.dynamixel.control_table import hardware_error_names
from hal.lab.servo_chain_arm import FAST_READ, FaultCounters, JointCalibration, ServoChainArm

__all__ = ["FAST_READ", "HOMING_OFFSET_WHERE", "DynamixelArm", "FaultCounters", "JointCalibration"]

HOMING_OFFSET_WHERE = "Homing Offset (address 20)"


class DynamixelArm(ServoChainArm):
    """J1, J2 and four held joints on six Dynamixel servos (X series, position mode)."""

    family: ClassVar[str] = "dynamixel"
    section: ClassVar[str] = "serial"
    default_model: ClassVar[Any] = XM430_W350
    homing_offset_where: ClassVar[str] = HOMING_OFFSET_WHERE

    def _make_client(self, url: str, **kwargs: Any) -> DynamixelClient:
        return DynamixelClient(url, **kwargs)  # looked up here, so a test may swap the class

    def _homing_offset(self, present: int, old_offset: int, target: int) -> tuple[int, int]:
        raw = present - old_offset
        return raw, target - raw

    def _offset_refused(self, offset: int) -> str | None:
        rule = self.model.table["homing_offset"].rule
        return rule.allowed() if rule is not None and rule.violation(offset) else None

    def _hardware_error_names(self, bits: int) -> tuple[str, ...]:
        return hardware_error_names(bits)

    def _describe_refusal(self, exc: BaseException, action: str) -> tuple[int | str | None, str] | None:
        if isinstance(exc, StatusError):
            return exc.device_id, f"status error {exc.number} ({exc.name}) during {action}"
        return None
