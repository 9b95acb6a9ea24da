"""The X-series models this build knows: each one's control table, units and model number.

Every table is the XM430-W350's (`control_table.X_SERIES_TABLE`) with what the model's own
e-manual page says differs: ranges and factory defaults of the limits, the items it lacks
(XL430-W250 and XC430-W150 have no current control: no Current Limit, Goal Current or Present
Current, but a Present Load in 0.1 %), the items it adds (the XM540's external ports, the
XL330's PWM Slope), and its units (current in 2.69 mA, or 1 mA on the XL330). Positions are
4096 pulses a turn and velocities 0.229 rev/min a unit on all of them.

The pages, all in ROBOTIS' e-manual repository (github.com/ROBOTIS-GIT/emanual), read at:
  xm430-w350.md  08551725617f8cdf053bc7c28c422b9ab10dadd4 (and 07fe860b, the ranges our table had)
  xm430-w210.md, xh430-w350.md, xh430-w210.md, xm540-w270.md, xc430-w150.md
                 028a13d257d7b1869b6f46af65d482c912b6852f
  xm540-w150.md  0292ceae28611420dbdeb65142d439faaa435c1d
  xl430-w250.md  00a4b781d5a52e9b62599ea084cabc11e33b3b46
  xl330-m288.md  c72095b10f044f4f9dc8d719de499eb779282713
(each under docs/en/dxl/x/). The numbers are written here from the pages' tables, not copied
from any program.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from .control_table import X_SERIES_TABLE, ControlTable, Register, Rule

__all__ = [
    "MODELS",
    "MODEL_NAMES",
    "XM430_W350",
    "ModelSpec",
    "by_name",
    "known_models",
    "model",
    "radians_to_ticks",
    "ticks_to_radians",
    "velocity_units_to_ticks_per_s",
]

EMANUAL = "ROBOTIS e-manual (github.com/ROBOTIS-GIT/emanual) docs/en/dxl/x/"


@dataclass(frozen=True)
class ModelSpec:
    """What differs between models: the table, and how ticks and units map to SI.

    `current_unit_ma` is None on a model without current control (no Current Limit item).
    """

    name: str
    model_number: int
    table: ControlTable
    document: str = ""
    ticks_per_rev: int = 4096
    centre_tick: int = 2048
    velocity_unit_rpm: float = 0.229  # one unit of velocity limit, profile/present velocity
    current_unit_ma: float | None = 2.69
    pwm_unit_percent: float = 0.113

    @property
    def has_current(self) -> bool:
        return self.table.has("current_limit")

    def velocity_rad_s(self, units: float) -> float:
        """Velocity register units (Velocity Limit, Profile/Present Velocity) -> rad/s."""
        return units * self.velocity_unit_rpm * 2.0 * math.pi / 60.0

    def velocity_units(self, rad_s: float) -> int:
        """rad/s -> whole velocity units, rounded down so the servo never goes faster."""
        return math.floor(rad_s * 60.0 / (2.0 * math.pi * self.velocity_unit_rpm) + 1e-9)

    def current_units(self, amps: float) -> int:
        """A current in A -> whole current units, rounded down. Raises ValueError on a model
        without current control."""
        if self.current_unit_ma is None:
            raise ValueError(f"{self.name} has no current control")
        return math.floor(amps * 1000.0 / self.current_unit_ma + 1e-9)

    def pwm_units(self, percent: float) -> int:
        """A PWM duty in % -> whole PWM units (0.113 %), rounded down."""
        return math.floor(percent / self.pwm_unit_percent + 1e-9)

    def allowed(self, item: str) -> tuple[int, int]:
        """The range the e-manual gives `item` (low, high). Raises KeyError when the model
        has no such item or it has no range."""
        rule = self.table[item].rule
        if rule is None or rule.low is None or rule.high is None:
            raise KeyError(f"{self.name}: {item} has no range")
        return rule.low, rule.high


# Drive Mode: the newer pages allow the reverse (bit 0) and time-based profile (bit 2) bits,
# "0 ~ 5"; the XM430-W350's and XL430-W250's also torque-on-by-goal-update (bit 3).
DRIVE_MODE_0_5 = Rule(bits=0b0101)
# Operating modes of a model without current control: velocity, position, extended, PWM.
NO_CURRENT_MODES = Rule(choices=frozenset({1, 3, 4, 16}))
NO_CURRENT_ITEMS = ("current_limit", "goal_current", "present_current")


def _present_load() -> Register:
    return Register("present_load", 126, 2, "R", "RAM", signed=True)


def _external_ports() -> tuple[Register, ...]:
    modes = tuple(Register(f"external_port_mode_{k}", 55 + k, 1, "RW", "EEPROM", 3, rule=Rule(0, 3)) for k in (1, 2, 3))
    data = tuple(Register(f"external_port_data_{k}", 150 + 2 * k, 2, "RW", "RAM") for k in (1, 2, 3))
    return modes + data


def _x430(current_limit: int, velocity_limit: int, position_p_gain: int = 800) -> ControlTable:
    """An XM/XH430's table: the XM430-W350's with its own current and velocity limits."""
    return X_SERIES_TABLE.variant(
        defaults={"current_limit": current_limit, "goal_current": current_limit,
                  "velocity_limit": velocity_limit, "position_p_gain": position_p_gain},
        rules={"current_limit": Rule(0, current_limit), "drive_mode": DRIVE_MODE_0_5},
    )


def _x540(velocity_limit: int) -> ControlTable:
    return X_SERIES_TABLE.variant(
        add=_external_ports(),
        defaults={"current_limit": 2047, "goal_current": 2047, "velocity_limit": velocity_limit},
        rules={"current_limit": Rule(0, 2047), "drive_mode": DRIVE_MODE_0_5},
    )


def _no_current(*, voltage: tuple[int, int], velocity_limit: int, drive_mode: Rule,
                defaults: Mapping[str, int]) -> ControlTable:
    """An XL430/XC430: no current control; a Present Load in 0.1 % where Present Current was."""
    low, high = voltage
    return X_SERIES_TABLE.variant(
        drop=NO_CURRENT_ITEMS,
        add=(_present_load(),),
        defaults={"max_voltage_limit": high, "min_voltage_limit": low, "velocity_limit": velocity_limit,
                  **defaults},
        rules={"max_voltage_limit": Rule(low, high), "min_voltage_limit": Rule(low, high),
               "operating_mode": NO_CURRENT_MODES, "drive_mode": drive_mode},
    )


# XL330-M288: a 5 V servo. Current in 1 mA units up to 1.75 A, voltage limits 3.1..7.0 V,
# velocity limit up to 2047, no 4.5 Mbps baud rate (0..6), a PWM Slope item at 62.
XL330_TABLE = X_SERIES_TABLE.variant(
    add=(Register("pwm_slope", 62, 1, "RW", "EEPROM", 140, rule=Rule(1, 255)),),
    defaults={"temperature_limit": 70, "max_voltage_limit": 70, "min_voltage_limit": 35,
              "current_limit": 1750, "goal_current": 1750, "velocity_limit": 445, "shutdown": 53,
              "velocity_i_gain": 1600, "velocity_p_gain": 180, "position_p_gain": 400,
              "present_input_voltage": 50},
    rules={"baud_rate": Rule(0, 6), "protocol_type": Rule(2, 22), "max_voltage_limit": Rule(31, 70),
           "min_voltage_limit": Rule(31, 70), "current_limit": Rule(0, 1750), "velocity_limit": Rule(0, 2047),
           "drive_mode": DRIVE_MODE_0_5},
)

_ALL = (
    ModelSpec("XM430-W350", 1020, X_SERIES_TABLE, EMANUAL + "xm430-w350.md"),
    ModelSpec("XM430-W210", 1030, _x430(1193, 330), EMANUAL + "xm430-w210.md"),
    ModelSpec("XH430-W350", 1000, _x430(648, 130, 900), EMANUAL + "xh430-w350.md"),
    ModelSpec("XH430-W210", 1010, _x430(648, 210, 900), EMANUAL + "xh430-w210.md"),
    ModelSpec("XM540-W270", 1120, _x540(128), EMANUAL + "xm540-w270.md"),
    ModelSpec("XM540-W150", 1130, _x540(230), EMANUAL + "xm540-w150.md"),
    ModelSpec("XL430-W250", 1060, _no_current(
        voltage=(60, 140), velocity_limit=265, drive_mode=X_SERIES_TABLE["drive_mode"].rule or DRIVE_MODE_0_5,
        defaults={"temperature_limit": 72, "velocity_i_gain": 1000, "position_d_gain": 4000,
                  "position_p_gain": 640}), EMANUAL + "xl430-w250.md", current_unit_ma=None),
    ModelSpec("XC430-W150", 1070, _no_current(
        voltage=(60, 160), velocity_limit=460, drive_mode=DRIVE_MODE_0_5,
        defaults={"moving_threshold": 20, "position_p_gain": 460}), EMANUAL + "xc430-w150.md",
        current_unit_ma=None),
    ModelSpec("XL330-M288", 1200, XL330_TABLE, EMANUAL + "xl330-m288.md", current_unit_ma=1.0),
)

MODELS: Mapping[int, ModelSpec] = MappingProxyType({m.model_number: m for m in _ALL})
MODEL_NAMES: Mapping[str, ModelSpec] = MappingProxyType({m.name: m for m in _ALL})
XM430_W350 = MODELS[1020]


def known_models() -> str:
    """The models this build knows, for a message: '1020 (XM430-W350), ...'."""
    return ", ".join(f"{m.model_number} ({m.name})" for m in MODELS.values())


def model(model_number: int) -> ModelSpec:
    """The model a ping's model number names. Raises KeyError naming the number and the
    models this build knows."""
    try:
        return MODELS[model_number]
    except KeyError:
        raise KeyError(f"unknown Dynamixel model number {model_number}; known: {known_models()}") from None


def by_name(name: str) -> ModelSpec:
    """The model the e-manual calls `name` (e.g. "XM540-W270"; case and a missing hyphen
    forgiven). Raises KeyError listing the names allowed, with the closest one."""
    wanted = name.strip().upper().replace("_", "-")
    for known, spec in MODEL_NAMES.items():
        if wanted in (known, known.replace("-", "")):
            return spec
    close = difflib.get_close_matches(wanted, list(MODEL_NAMES), n=1, cutoff=0.6)
    hint = f"did you mean {close[0]}? " if close else ""
    raise KeyError(f"unknown Dynamixel model {name!r}; {hint}allowed: {', '.join(MODEL_NAMES)}")


def ticks_to_radians(ticks: int, spec: ModelSpec = XM430_W350) -> float:
    """Position ticks -> radians, 0 rad at the centre tick (2048 on the X series)."""
    return (ticks - spec.centre_tick) * 2.0 * math.pi / spec.ticks_per_rev


def radians_to_ticks(radians: float, spec: ModelSpec = XM430_W350) -> int:
    return round(radians * spec.ticks_per_rev / (2.0 * math.pi)) + spec.centre_tick


def velocity_units_to_ticks_per_s(units: int, spec: ModelSpec = XM430_W350) -> float:
    return units * spec.velocity_unit_rpm / 60.0 * spec.ticks_per_rev
