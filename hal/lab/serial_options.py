"""The `[serial]` section's schema: what the host must know about the lab's Dynamixel chain.

Apart from the backend (`hal.lab.serial_robot`) so that reading a config never loads the
Dynamixel code: the emulated chain of `[sim]` shares `ChainOptions`, and every sim command
reads it. See `hal.lab.serial_robot` for the section as a lab writes it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from pydantic import Field, field_validator

from hal.config_schema import Strict, bus_ids, signs
from hal.lab.camera_options import CameraOptions, UsbCameraOptions

__all__ = ["BAUD_RATES", "DEFAULT_ZERO_OFFSETS", "ChainOptions", "DynamixelChainOptions", "LabChainOptions", "Options",
           "ServoLimits"]

BAUD_RATES = (57600, 115200, 1000000, 2000000, 3000000, 4000000, 4500000)  # what X-series servos offer

# Joint angle 0 at these ticks keeps the default limits (J1 30..110 deg, J2 60..180 deg) on
# one turn of 0..4095; the real values come from the calibration wizard.
DEFAULT_ZERO_OFFSETS = (1024, 683, 2048, 2048, 2048, 2048)


@dataclass(frozen=True)
class ServoLimits:
    """Limits the arm writes into every servo at configuration (EEPROM, torque off), in SI;
    the arm converts each into the servo's own units by its model. None: the servo keeps its own."""

    velocity_limit_deg_s: float | None = None  # Velocity Limit: the servo's top speed
    current_limit_a: float | None = None  # Current Limit, on models with current control
    pwm_limit_percent: float | None = None  # PWM Limit: the share of supply voltage


class ChainOptions(Strict):
    """What the host must know about the chain: ids, calibration, timing of the protocol."""

    ids: tuple[int, int, int, int, int, int] = Field(
        (1, 2, 3, 4, 5, 6), description="servo ids: J1, J2, then the four held joints (ours)"
    )
    zero_offset_ticks: tuple[int, int, int, int, int, int] = Field(
        DEFAULT_ZERO_OFFSETS, description="servo tick at joint angle 0, per id (calibration)"
    )
    direction: tuple[int, int, int, int, int, int] = Field(
        (1, 1, 1, 1, 1, 1), description="+1 when ticks grow with the joint angle, -1 otherwise (calibration)"
    )
    timeout_s: float = Field(0.1, gt=0.0, le=5.0, description="wait for a status packet, s (ours)")
    retries: int = Field(
        2, ge=0, le=10, description="retries of a lost or garbled reply before a fault (ours)"
    )
    following_error_deg: float = Field(
        5.0, gt=0.0, le=90.0, description="a joint this far from its goal and not moving is stuck, deg (ours)"
    )
    stall_timeout_s: float = Field(0.5, gt=0.0, le=10.0, description="for this long, s (ours)")
    held_margin_deg: float = Field(
        2.0, gt=0.0, le=20.0, description="servo limits of a held joint: hold position +- this, deg (ours)"
    )

    @field_validator("ids")
    @classmethod
    def _ids(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        return bus_ids(v, 0, 252, "servo ids")

    @field_validator("zero_offset_ticks")
    @classmethod
    def _offsets(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if any(not 0 <= t <= 4095 for t in v):
            raise ValueError(f"zero offsets must be ticks in 0..4095, got {list(v)}")
        return v

    @field_validator("direction")
    @classmethod
    def _directions(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        return signs(v)

    def arm_kwargs(self) -> dict[str, Any]:
        return {
            "ids": self.ids,
            "zero_offset_ticks": self.zero_offset_ticks,
            "directions": self.direction,
            "timeout_s": self.timeout_s,
            "retries": self.retries,
            "following_error_deg": self.following_error_deg,
            "stall_timeout_s": self.stall_timeout_s,
            "held_margin_deg": self.held_margin_deg,
        }


class DynamixelChainOptions(ChainOptions):
    """A Dynamixel X-series chain: the shared chain options and the limits written in each
    servo's model's units at configuration."""

    velocity_limit_deg_s: float | None = Field(
        None, gt=0.0, le=3600.0,
        description="written into every servo's Velocity Limit in its model's units (0.229 rev/min); "
                    "unset = the servo's own (ours)",
    )
    current_limit_a: float | None = Field(
        None, gt=0.0, le=10.0,
        description="written into every servo's Current Limit in its model's units (2.69 mA, XL330 1 mA); "
                    "left off on models without current control (XL430, XC430); unset = the servo's own (ours)",
    )
    pwm_limit_percent: float | None = Field(
        None, gt=0.0, le=100.0,
        description="written into every servo's PWM Limit (0.113 %); unset = the servo's own (ours)",
    )

    def arm_kwargs(self) -> dict[str, Any]:
        return {**super().arm_kwargs(), "servo_limits": ServoLimits(
            self.velocity_limit_deg_s, self.current_limit_a, self.pwm_limit_percent)}


class LabChainOptions(ChainOptions):
    """A lab's serial chain, whatever its protocol: the adapter's port, its rate and the camera."""

    section: ClassVar[str] = "serial"  # where a lab writes it, for the messages

    # No default: /dev/ttyUSB0 is whichever adapter the kernel numbered first this boot, so a
    # default would open the wrong device as readily as the right one.
    port: str | None = Field(
        None,
        min_length=1,
        description="required for the serial backend, no default: any pyserial URL, best the adapter's "
                    "stable /dev/serial/by-id/... path (`pointing devices` lists them) (ours)",
    )
    baudrate: int = Field(
        57600, description="line rate, baud: the servos' Baud Rate register (XM430 default 57600)"
    )
    camera: CameraOptions = Field(default_factory=UsbCameraOptions, description="the camera over the table")

    def unset_required(self) -> dict[str, str]:
        """Keys the serial backend needs that have no default, with why: checked when the
        config names this backend, and again when the arm is opened."""
        if self.port is not None:
            return {}
        return {"port": "not set, and there is no default (a /dev/ttyUSBn number changes across reboots); run "
                        f"`pointing devices` and set [{self.section}] port to the adapter's /dev/serial/by-id/... path"}


class Options(DynamixelChainOptions, LabChainOptions):
    """`[serial]`: the lab's Dynamixel chain."""

    @field_validator("baudrate")
    @classmethod
    def _baud(cls, v: int) -> int:
        if v not in BAUD_RATES:
            rates = ", ".join(str(b) for b in BAUD_RATES)
            raise ValueError(f"{v} is not a Dynamixel X-series rate ({rates})")
        return v
