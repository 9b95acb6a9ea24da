"""The arm on a chain of Dynamixel Protocol 2.0 servos (X series): `ServoChainArm` with
ROBOTIS' client, the Homing Offset register (address 20, two's complement, Present Position
= encoder + Homing Offset), and the X series' models. See `hal.lab.servo_chain_arm` for the
arm itself.

Models: the model number each servo answers a ping with picks its control table
(`firmware_iface.dynamixel.models`), so a chain may mix any X-series models this build knows
and no config names them; a model it does not know is refused at configuration, naming the
servo, its model number and the models known. Every conversion follows the servo's own table:
ticks a turn, the homing offset's range, and the optional velocity, current and PWM limits
written at configuration in that model's units (0.229 rev/min, 2.69 mA or 1 mA, 0.113 %).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

from firmware_iface.dynamixel import DynamixelClient, StatusError
from firmware_iface.dynamixel.control_table import hardware_error_names
from firmware_iface.dynamixel.models import MODELS, XM430_W350, known_models
from hal.errors import DeviceFault
from hal.lab.serial_options import ServoLimits
from hal.lab.servo_chain_arm import FAST_READ, FaultCounters, JointCalibration, ServoChainArm

__all__ = ["FAST_READ", "HOMING_OFFSET_WHERE", "DynamixelArm", "FaultCounters", "JointCalibration"]

HOMING_OFFSET_WHERE = "Homing Offset (address 20)"


class DynamixelArm(ServoChainArm):
    """J1, J2 and four held joints on six Dynamixel servos (X series, position mode).
    `servo_limits`: the optional velocity, current and PWM limits written at configuration."""

    family: ClassVar[str] = "dynamixel"
    section: ClassVar[str] = "serial"
    default_model: ClassVar[Any] = XM430_W350
    homing_offset_where: ClassVar[str] = HOMING_OFFSET_WHERE

    def __init__(self, *args: Any, servo_limits: ServoLimits | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.servo_limits = servo_limits or ServoLimits()

    def _make_client(self, url: str, **kwargs: Any) -> DynamixelClient:
        return DynamixelClient(url, **kwargs)  # looked up here, so a test may swap the class

    def _model_for(self, device_id: int, model_number: int) -> Any:
        spec = MODELS.get(model_number)
        if spec is None:
            raise DeviceFault(
                self.device_name,
                f"servo id {device_id} on {self.url} is model {model_number}, which this build does not know; "
                f"known: {known_models()}",
            )
        return spec

    def _write_servo_limits(self, device_id: int) -> str | None:
        """`servo_limits` in this servo's units: refused (DeviceFault) where the value lies
        outside the range its model's e-manual gives; a current limit on a model without
        current control is left off and said so."""
        limits, spec, client = self.servo_limits, self.models[device_id], self._require_client()
        wanted: list[tuple[str, int, str]] = []  # (item, units, the value as asked)
        applied: list[str] = []
        left_off: list[str] = []
        if limits.velocity_limit_deg_s is not None:
            units = spec.velocity_units(math.radians(limits.velocity_limit_deg_s))
            wanted.append(("velocity_limit", units, f"{limits.velocity_limit_deg_s:g} deg/s"))
        if limits.current_limit_a is not None:
            if spec.has_current:
                wanted.append(("current_limit", spec.current_units(limits.current_limit_a),
                               f"{limits.current_limit_a:g} A"))
            else:
                left_off.append(f"current limit left off: the {spec.name} has no current control")
        if limits.pwm_limit_percent is not None:
            wanted.append(("pwm_limit", spec.pwm_units(limits.pwm_limit_percent), f"{limits.pwm_limit_percent:g} %"))
        for item, units, asked in wanted:
            low, high = spec.allowed(item)
            if not low <= units <= high:
                raise DeviceFault(
                    self.device_name,
                    f"servo id {device_id} ({spec.name}) on {self.url}: {item} {asked} is {units} units, "
                    f"outside the {low}..{high} its e-manual allows",
                )
            with self._faults(device_id, f"configuration (write {item} {units})"):
                client.write_register(device_id, item, units)
            applied.append(f"{item} {units} ({asked})")
        return f"{spec.name}: " + "; ".join(applied + left_off) if applied or left_off else None

    def _homing_offset(self, present: int, old_offset: int, target: int) -> tuple[int, int]:
        raw = present - old_offset
        return raw, target - raw

    def _offset_refused(self, device_id: int, offset: int) -> str | None:
        rule = self.models.get(device_id, self.model).table["homing_offset"].rule
        return rule.allowed() if rule is not None and rule.violation(offset) else None

    def _hardware_error_names(self, bits: int) -> tuple[str, ...]:
        return hardware_error_names(bits)

    def _describe_refusal(self, exc: BaseException, action: str) -> tuple[int | str | None, str] | None:
        if isinstance(exc, StatusError):
            return exc.device_id, f"status error {exc.number} ({exc.name}) during {action}"
        return None
