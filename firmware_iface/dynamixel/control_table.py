"""The X-series control table as data: items, their access, area and the e-manual's ranges.

The same tables serve the client (to know addresses, sizes and signedness) and the emulator
(to lay out each servo's memory and its factory defaults), in the way canopen's CiA 402
profile tables serve both sides. `X_SERIES_TABLE` is the XM430-W350's; the other models'
tables are variants of it (`ControlTable.variant`), kept in `models`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Literal

from .errors import ACCESS, DATA_LENGTH, DATA_LIMIT, DATA_RANGE, OK

Access = Literal["R", "RW"]
Area = Literal["EEPROM", "RAM"]


@dataclass(frozen=True)
class Rule:
    """What the e-manual lets a register hold. A value outside `low..high`, not among
    `choices` or with a bit outside `bits` is a data range error; one beyond plus or minus the
    register named by `within` (a goal past its limit register) is a data limit error."""

    low: int | None = None
    high: int | None = None
    choices: frozenset[int] | None = None
    bits: int | None = None
    within: str | None = None

    def violation(self, value: int, limit: int | None = None) -> int:
        """The status error number a write of `value` earns (0: allowed); `limit` is the
        value of the register named by `within`."""
        if (self.low is not None and value < self.low) or (self.high is not None and value > self.high):
            return DATA_RANGE
        if self.choices is not None and value not in self.choices:
            return DATA_RANGE
        if self.bits is not None and value & ~self.bits:
            return DATA_RANGE
        if limit is not None and not -limit <= value <= limit:
            return DATA_LIMIT
        return OK

    def allowed(self, limit: int | None = None) -> str:
        """The rule in words, for a refusal's message."""
        parts = []
        if self.low is not None or self.high is not None:
            parts.append(f"{self.low}..{self.high}")
        if self.choices is not None:
            parts.append("one of " + ", ".join(map(str, sorted(self.choices))))
        if self.bits is not None:
            parts.append(f"only bits of 0x{self.bits:02X}")
        if self.within is not None:
            parts.append(f"within +-{self.within}" + ("" if limit is None else f" ({limit})"))
        return "; ".join(parts) or "any value"


@dataclass(frozen=True)
class Register:
    name: str
    address: int
    size: int
    access: Access
    area: Area
    default: int = 0
    signed: bool = False
    rule: Rule | None = None

    @property
    def end(self) -> int:
        return self.address + self.size

    @property
    def lowest(self) -> int:
        return -(1 << (8 * self.size - 1)) if self.signed else 0

    @property
    def highest(self) -> int:
        return (1 << (8 * self.size - (1 if self.signed else 0))) - 1

    def saturate(self, value: float) -> int:
        """`value` moved into what the register can hold (and rounded, when not whole)."""
        return round(min(max(value, self.lowest), self.highest))

    def encode(self, value: int) -> bytes:
        return int(value).to_bytes(self.size, "little", signed=self.signed)

    def decode(self, data: bytes) -> int:
        return int.from_bytes(data[: self.size], "little", signed=self.signed)

    def why_refused(self, number: int) -> str:
        """What a status error number says about a write of this register, for a message."""
        if number == DATA_RANGE and self.rule is not None:
            return f"allowed {self.rule.allowed()}"
        if number == DATA_LIMIT:
            limit = self.rule.within if self.rule is not None and self.rule.within else \
                "min_position_limit..max_position_limit in position mode"
            return f"beyond its limit ({limit})"
        if number == DATA_LENGTH:
            return f"it is {self.size} bytes, written whole"
        if number == ACCESS:
            return "read-only" if self.access == "R" else f"{self.area}: EEPROM is writable only with torque off"
        return ""


@dataclass(frozen=True)
class ControlTable:
    registers: Mapping[str, Register]

    def __getitem__(self, name: str) -> Register:
        return self.registers[name]

    @property
    def size(self) -> int:
        return max(r.end for r in self.registers.values())

    @property
    def eeprom_end(self) -> int:
        # Everything below the first RAM register is EEPROM, locked while torque is on.
        return min(r.address for r in self.registers.values() if r.area == "RAM")

    def defaults(self) -> bytearray:
        memory = bytearray(self.size)
        for reg in self.registers.values():
            memory[reg.address : reg.end] = reg.encode(reg.default)
        return memory

    def variant(
        self,
        *,
        drop: tuple[str, ...] = (),
        add: tuple[Register, ...] = (),
        defaults: Mapping[str, int] | None = None,
        rules: Mapping[str, Rule] | None = None,
    ) -> ControlTable:
        """Another model's table: these items dropped, these added, these factory defaults
        and these rules instead. Raises ValueError for a name the table does not have or an
        added item that overlaps another."""
        registers = dict(self.registers)
        unknown = [n for n in (*drop, *(defaults or {}), *(rules or {})) if n not in registers
                   and n not in {r.name for r in add}]
        if unknown:
            raise ValueError(f"no item {', '.join(unknown)} in the table")
        for name in drop:
            del registers[name]
        for reg in add:
            clash = [r.name for r in registers.values() if r.address < reg.end and reg.address < r.end]
            if clash:
                raise ValueError(f"{reg.name} at {reg.address} overlaps {', '.join(clash)}")
            registers[reg.name] = reg
        for name, value in (defaults or {}).items():
            registers[name] = replace(registers[name], default=value)
        for name, rule in (rules or {}).items():
            registers[name] = replace(registers[name], rule=rule)
        ordered = sorted(registers.values(), key=lambda r: r.address)
        return ControlTable(MappingProxyType({r.name: r for r in ordered}))

    def has(self, name: str) -> bool:
        return name in self.registers


def _table(rows: list[tuple], rules: Mapping[str, Rule]) -> ControlTable:
    registers = {row[0]: replace(Register(*row), rule=rules.get(row[0])) for row in rows}
    return ControlTable(MappingProxyType(registers))


GAIN = Rule(0, 16383)
# The ranges of the XM430-W350's e-manual. Goal Position's limit depends on the operating mode
# (the min/max position limit registers in position mode), which `servo_model` checks; its rule
# here is the extended modes' range.
X_SERIES_RULES: Mapping[str, Rule] = MappingProxyType({
    "id": Rule(0, 252),
    "baud_rate": Rule(0, 7),
    "return_delay_time": Rule(0, 254),
    "drive_mode": Rule(bits=0b1101),  # reverse, time-based profile, torque on by goal update
    "operating_mode": Rule(choices=frozenset({0, 1, 3, 4, 5, 16})),
    "secondary_id": Rule(0, 255),  # 253..255 switch it off
    "protocol_type": Rule(1, 2),
    "homing_offset": Rule(-1_044_479, 1_044_479),
    "moving_threshold": Rule(0, 1023),
    "temperature_limit": Rule(0, 100),
    "max_voltage_limit": Rule(95, 160),
    "min_voltage_limit": Rule(95, 160),
    "pwm_limit": Rule(0, 885),
    "current_limit": Rule(0, 1193),
    "velocity_limit": Rule(0, 1023),
    "max_position_limit": Rule(0, 4095),
    "min_position_limit": Rule(0, 4095),
    "startup_configuration": Rule(bits=0b11),  # torque on at boot, restore the RAM backup
    "shutdown": Rule(bits=0b111101),  # the hardware error bits that may shut the motor down
    "torque_enable": Rule(0, 1),
    "led": Rule(0, 1),
    "status_return_level": Rule(0, 2),
    "velocity_i_gain": GAIN, "velocity_p_gain": GAIN, "position_d_gain": GAIN, "position_i_gain": GAIN,
    "position_p_gain": GAIN, "feedforward_2nd_gain": GAIN, "feedforward_1st_gain": GAIN,
    "bus_watchdog": Rule(0, 127),  # 0 switches it off
    "goal_pwm": Rule(within="pwm_limit"),
    "goal_current": Rule(within="current_limit"),
    "goal_velocity": Rule(within="velocity_limit"),
    "profile_acceleration": Rule(0, 32767),
    "profile_velocity": Rule(0, 32767),
    "goal_position": Rule(-1_048_575, 1_048_575),
})

# XM430-W350, from its e-manual page (ROBOTIS-GIT/emanual, docs/en/dxl/x/xm430-w350.md):
# (name, address, size, access, area, default, signed). The other models' tables are variants.
X_SERIES_TABLE = _table([
    ("model_number", 0, 2, "R", "EEPROM", 1020),
    ("model_information", 2, 4, "R", "EEPROM", 0),
    ("firmware_version", 6, 1, "R", "EEPROM", 48),
    ("id", 7, 1, "RW", "EEPROM", 1),
    ("baud_rate", 8, 1, "RW", "EEPROM", 1),
    ("return_delay_time", 9, 1, "RW", "EEPROM", 250),
    ("drive_mode", 10, 1, "RW", "EEPROM", 0),
    ("operating_mode", 11, 1, "RW", "EEPROM", 3),
    ("secondary_id", 12, 1, "RW", "EEPROM", 255),
    ("protocol_type", 13, 1, "RW", "EEPROM", 2),
    ("homing_offset", 20, 4, "RW", "EEPROM", 0, True),
    ("moving_threshold", 24, 4, "RW", "EEPROM", 10),
    ("temperature_limit", 31, 1, "RW", "EEPROM", 80),
    ("max_voltage_limit", 32, 2, "RW", "EEPROM", 160),
    ("min_voltage_limit", 34, 2, "RW", "EEPROM", 95),
    ("pwm_limit", 36, 2, "RW", "EEPROM", 885),
    ("current_limit", 38, 2, "RW", "EEPROM", 1193),
    ("velocity_limit", 44, 4, "RW", "EEPROM", 200),
    ("max_position_limit", 48, 4, "RW", "EEPROM", 4095),
    ("min_position_limit", 52, 4, "RW", "EEPROM", 0),
    ("startup_configuration", 60, 1, "RW", "EEPROM", 0),
    ("shutdown", 63, 1, "RW", "EEPROM", 52),
    ("torque_enable", 64, 1, "RW", "RAM", 0),
    ("led", 65, 1, "RW", "RAM", 0),
    ("status_return_level", 68, 1, "RW", "RAM", 2),
    ("registered_instruction", 69, 1, "R", "RAM", 0),
    ("hardware_error_status", 70, 1, "R", "RAM", 0),
    ("velocity_i_gain", 76, 2, "RW", "RAM", 1920),
    ("velocity_p_gain", 78, 2, "RW", "RAM", 100),
    ("position_d_gain", 80, 2, "RW", "RAM", 0),
    ("position_i_gain", 82, 2, "RW", "RAM", 0),
    ("position_p_gain", 84, 2, "RW", "RAM", 800),
    ("feedforward_2nd_gain", 88, 2, "RW", "RAM", 0),
    ("feedforward_1st_gain", 90, 2, "RW", "RAM", 0),
    ("bus_watchdog", 98, 1, "RW", "RAM", 0),
    ("goal_pwm", 100, 2, "RW", "RAM", 885, True),
    ("goal_current", 102, 2, "RW", "RAM", 1193, True),
    ("goal_velocity", 104, 4, "RW", "RAM", 0, True),
    ("profile_acceleration", 108, 4, "RW", "RAM", 0),
    ("profile_velocity", 112, 4, "RW", "RAM", 0),
    ("goal_position", 116, 4, "RW", "RAM", 0, True),
    ("realtime_tick", 120, 2, "R", "RAM", 0),
    ("moving", 122, 1, "R", "RAM", 0),
    ("moving_status", 123, 1, "R", "RAM", 0),
    ("present_pwm", 124, 2, "R", "RAM", 0, True),
    ("present_current", 126, 2, "R", "RAM", 0, True),
    ("present_velocity", 128, 4, "R", "RAM", 0, True),
    ("present_position", 132, 4, "R", "RAM", 0, True),
    ("velocity_trajectory", 136, 4, "R", "RAM", 0, True),
    ("position_trajectory", 140, 4, "R", "RAM", 0, True),
    ("present_input_voltage", 144, 2, "R", "RAM", 120),
    ("present_temperature", 146, 1, "R", "RAM", 30),
    ("backup_ready", 147, 1, "R", "RAM", 0),
], X_SERIES_RULES)

# Operating mode values (register 11).
OPERATING_MODES: Mapping[str, int] = MappingProxyType({
    "current": 0, "velocity": 1, "position": 3, "extended_position": 4,
    "current_based_position": 5, "pwm": 16,
})

# Hardware Error Status (register 70): bit -> name.
HARDWARE_ERROR_BITS: Mapping[int, str] = MappingProxyType({
    0: "input_voltage", 2: "overheating", 3: "motor_encoder", 4: "electrical_shock", 5: "overload",
})

# Baud Rate register (8) value -> bit/s.
BAUD_RATES: Mapping[int, int] = MappingProxyType({
    0: 9600, 1: 57600, 2: 115200, 3: 1_000_000, 4: 2_000_000, 5: 3_000_000, 6: 4_000_000, 7: 4_500_000,
})


def hardware_error_names(bits: int) -> tuple[str, ...]:
    return tuple(name for bit, name in HARDWARE_ERROR_BITS.items() if bits & (1 << bit))
