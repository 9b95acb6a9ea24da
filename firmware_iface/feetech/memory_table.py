"""The STS3215's memory table, kept as data: addresses, sizes, access, ranges, sign bits.

Source: Feetech's STS3215 memory table (the vendor's spreadsheet, English edition: address,
bytes, initial value, storage area, authority, minimum and maximum), cross-checked against the
addresses of the vendor's Python SDK (`scservo_sdk.sms_sts`, ftservo-python-sdk 2.0.1).
Where the two disagree the spreadsheet wins; see docs/feetech.md for what we read and how.

Two-byte fields are little-endian (the STS/SMS series; the older SCS series is big-endian).
Signed fields are sign-magnitude, not two's complement: the sign is one bit of the field
(bit 11 of the homing offset, bit 15 of positions and speeds, bit 10 of the load) and the
other bits hold the magnitude.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

Access = Literal["R", "RW"]
Area = Literal["EEPROM", "SRAM"]


def to_sign_magnitude(value: int, sign_bit: int) -> int:
    """`value` as the servo stores it: magnitude below `sign_bit`, the sign in it.

    Raises:
        ValueError: the magnitude needs the sign bit or more.
    """
    magnitude = abs(int(value))
    if magnitude >= 1 << sign_bit:
        raise ValueError(f"{value} does not fit a sign-magnitude field with its sign in bit {sign_bit}")
    return magnitude | (1 << sign_bit) if value < 0 else magnitude


def from_sign_magnitude(raw: int, sign_bit: int) -> int:
    """The value of a sign-magnitude field (bits above the sign bit are ignored, as the SDK does)."""
    magnitude = raw & ((1 << sign_bit) - 1)
    return -magnitude if raw & (1 << sign_bit) else magnitude


@dataclass(frozen=True)
class Field:
    """One item of the table; `low..high` is the vendor's range (None: read-only, no range)."""

    name: str
    address: int
    size: int
    access: Access
    area: Area
    default: int = 0
    low: int | None = None
    high: int | None = None
    sign_bit: int | None = None

    @property
    def end(self) -> int:
        return self.address + self.size

    def encode(self, value: int) -> bytes:
        """Little-endian bytes of `value` (sign-magnitude for a signed field).

        Raises:
            ValueError: the value does not fit the field.
        """
        raw = int(value) if self.sign_bit is None else to_sign_magnitude(value, self.sign_bit)
        return raw.to_bytes(self.size, "little")

    def decode(self, data: bytes | bytearray) -> int:
        raw = int.from_bytes(data[: self.size], "little")
        return raw if self.sign_bit is None else from_sign_magnitude(raw, self.sign_bit)

    def allows(self, value: int) -> bool:
        return (self.low is None or value >= self.low) and (self.high is None or value <= self.high)

    def allowed(self) -> str:
        """The range in words, for a message."""
        if self.access == "R":
            return "read-only"
        return f"{self.low}..{self.high}"


@dataclass(frozen=True)
class MemoryTable:
    fields: Mapping[str, Field]

    def __getitem__(self, name: str) -> Field:
        return self.fields[name]

    @property
    def size(self) -> int:
        return max(f.end for f in self.fields.values())

    @property
    def eeprom_end(self) -> int:
        return min(f.address for f in self.fields.values() if f.area == "SRAM")

    def at(self, address: int) -> Field | None:
        """The field a byte address belongs to (None: a reserved address)."""
        return next((f for f in self.fields.values() if f.address <= address < f.end), None)

    def defaults(self) -> bytearray:
        memory = bytearray(self.size)
        for f in self.fields.values():
            memory[f.address : f.end] = f.encode(f.default)
        return memory


def _table(rows: list[tuple]) -> MemoryTable:
    return MemoryTable(MappingProxyType({row[0]: Field(*row) for row in rows}))


# (name, address, size, access, area, default, low, high, sign bit), in the spreadsheet's order.
STS3215_TABLE = _table([
    ("firmware_major", 0, 1, "R", "EEPROM", 3),
    ("firmware_minor", 1, 1, "R", "EEPROM", 6),
    # Addresses 3 and 4, "servo main / sub version" (9, 3), read as one word: the model number
    # 777 that the SDK's ping reads.
    ("model_number", 3, 2, "R", "EEPROM", 777),
    ("id", 5, 1, "RW", "EEPROM", 1, 0, 253),
    ("baud_rate", 6, 1, "RW", "EEPROM", 0, 0, 7),
    ("return_delay", 7, 1, "RW", "EEPROM", 0, 0, 254),  # 2 us per unit
    ("status_return_level", 8, 1, "RW", "EEPROM", 1, 0, 1),
    ("min_angle_limit", 9, 2, "RW", "EEPROM", 0, 0, 4094),
    ("max_angle_limit", 11, 2, "RW", "EEPROM", 4095, 1, 4095),
    ("max_temperature", 13, 1, "RW", "EEPROM", 70, 0, 100),  # deg C
    ("max_voltage", 14, 1, "RW", "EEPROM", 80, 0, 254),  # 0.1 V
    ("min_voltage", 15, 1, "RW", "EEPROM", 40, 0, 254),  # 0.1 V
    ("max_torque", 16, 2, "RW", "EEPROM", 1000, 0, 1000),  # 0.1 %
    ("phase", 18, 1, "RW", "EEPROM", 12, 0, 254),
    ("unloading_condition", 19, 1, "RW", "EEPROM", 44, 0, 254),  # status bits that drop torque
    ("led_alarm_condition", 20, 1, "RW", "EEPROM", 47, 0, 254),
    ("p_coefficient", 21, 1, "RW", "EEPROM", 32, 0, 254),
    ("d_coefficient", 22, 1, "RW", "EEPROM", 32, 0, 254),
    ("i_coefficient", 23, 1, "RW", "EEPROM", 0, 0, 254),
    ("minimum_startup_force", 24, 2, "RW", "EEPROM", 16, 0, 1000),
    ("cw_dead_zone", 26, 1, "RW", "EEPROM", 1, 0, 32),
    ("ccw_dead_zone", 27, 1, "RW", "EEPROM", 1, 0, 32),
    ("protection_current", 28, 2, "RW", "EEPROM", 500, 0, 511),  # 6.5 mA
    ("angular_resolution", 30, 1, "RW", "EEPROM", 1, 1, 100),
    ("homing_offset", 31, 2, "RW", "EEPROM", 0, -2047, 2047, 11),  # "position correction"
    # The range column says 0..2; the same row documents mode 3 (step servo), so 3 is allowed.
    ("mode", 33, 1, "RW", "EEPROM", 0, 0, 3),
    ("protective_torque", 34, 1, "RW", "EEPROM", 20, 0, 254),
    ("protection_time", 35, 1, "RW", "EEPROM", 200, 0, 254),
    ("overload_torque", 36, 1, "RW", "EEPROM", 80, 0, 254),
    ("speed_p_coefficient", 37, 1, "RW", "EEPROM", 10, 0, 254),
    ("overcurrent_protection_time", 38, 1, "RW", "EEPROM", 200, 0, 254),
    ("speed_i_coefficient", 39, 1, "RW", "EEPROM", 10, 0, 254),
    ("torque_enable", 40, 1, "RW", "SRAM", 0, 0, 128),  # 0, 1, 2 or 128 (below)
    ("acceleration", 41, 1, "RW", "SRAM", 0, 0, 254),  # 100 steps/s^2
    ("goal_position", 42, 2, "RW", "SRAM", 0, -32766, 32766, 15),
    ("goal_time", 44, 2, "RW", "SRAM", 0, 0, 1000),
    ("goal_speed", 46, 2, "RW", "SRAM", 0, 0, 254),  # steps/s; 0: the servo's top speed
    ("torque_limit", 48, 2, "RW", "SRAM", 1000, 0, 1000),
    ("lock", 55, 1, "RW", "SRAM", 0, 0, 1),
    ("present_position", 56, 2, "R", "SRAM", 0, None, None, 15),
    ("present_speed", 58, 2, "R", "SRAM", 0, None, None, 15),
    ("present_load", 60, 2, "R", "SRAM", 0, None, None, 10),
    ("present_voltage", 62, 1, "R", "SRAM", 74),  # 0.1 V
    ("present_temperature", 63, 1, "R", "SRAM", 30),
    ("async_write_flag", 64, 1, "R", "SRAM", 0),  # a reg write waits for its action
    ("status", 65, 1, "R", "SRAM", 0),
    ("moving", 66, 1, "R", "SRAM", 0),
    ("present_current", 69, 2, "R", "SRAM", 0),  # 6.5 mA
])

# Torque Enable's values: 0 off, 1 on, 2 damped (ours: treated as off for motion), and 128,
# which writes the homing offset so that the present position reads 2048.
TORQUE_VALUES = frozenset({0, 1, 2, 128})
SET_MIDDLE = 128

# The Lock field: 0 saves what is written to the EEPROM through a power cycle, 1 does not.
UNLOCKED, LOCKED = 0, 1

# Mode (address 33): 0 position servo, 1 constant speed, 2 PWM open loop, 3 step servo.
POSITION_MODE = 0

# The status bits (address 65 and the error byte of every status packet), as the SDK names
# them: bit 0 input voltage, 1 angle sensor, 2 overheat, 3 over-current ("OverEle"), 5 overload.
# The spreadsheet's bit 4 ("angle") has no name in the SDK and is kept unnamed.
STATUS_BITS: Mapping[int, str] = MappingProxyType({
    0: "input_voltage", 1: "angle_sensor", 2: "overheat", 3: "overcurrent", 5: "overload",
})
OVERLOAD_BIT = 5

# Baud Rate (address 6) index -> bit/s, the vendor's table (SDK and spreadsheet agree).
# LeRobot's table differs at 5..7 (57600, 38400, 19200); the vendor's is the one used here.
BAUD_RATES: Mapping[int, int] = MappingProxyType({
    0: 1_000_000, 1: 500_000, 2: 250_000, 3: 128_000, 4: 115_200, 5: 76_800, 6: 57_600, 7: 38_400,
})


def status_names(bits: int) -> tuple[str, ...]:
    """The names of the status bits set in `bits` (an unnamed bit as 'bit N')."""
    return tuple(STATUS_BITS.get(bit, f"bit {bit}") for bit in range(8) if bits & (1 << bit))


@dataclass(frozen=True)
class ModelSpec:
    """A Feetech model: its table and how ticks map to angles."""

    name: str
    model_number: int
    table: MemoryTable
    ticks_per_rev: int = 4096
    centre_tick: int = 2048
    top_speed_ticks_per_s: float = 3072.0  # with goal speed 0: about 45 rpm (ours)


STS3215 = ModelSpec("STS3215", 777, STS3215_TABLE)
MODELS: Mapping[int, ModelSpec] = MappingProxyType({STS3215.model_number: STS3215})


def ticks_to_radians(ticks: int, spec: ModelSpec = STS3215) -> float:
    """Position ticks -> radians, 0 rad at the centre tick (2048)."""
    return (ticks - spec.centre_tick) * 2.0 * math.pi / spec.ticks_per_rev
