"""The X-series control tables, one per model, and the tick and unit conversions, as data."""

from __future__ import annotations

import math

import pytest

from firmware_iface.dynamixel.control_table import X_SERIES_TABLE, Register, hardware_error_names
from firmware_iface.dynamixel.models import (
    MODELS,
    XM430_W350,
    by_name,
    model,
    radians_to_ticks,
    ticks_to_radians,
)
from tests.firmware_iface.dynamixel_manual import MANUAL_MODELS

# The addresses the lab's code depends on, from the XM430-W350 e-Manual: (address, size).
DOCUMENTED = {
    "model_number": (0, 2), "firmware_version": (6, 1), "id": (7, 1), "baud_rate": (8, 1),
    "return_delay_time": (9, 1), "drive_mode": (10, 1), "operating_mode": (11, 1),
    "homing_offset": (20, 4), "max_position_limit": (48, 4), "min_position_limit": (52, 4),
    "torque_enable": (64, 1), "led": (65, 1), "status_return_level": (68, 1),
    "hardware_error_status": (70, 1), "profile_acceleration": (108, 4), "profile_velocity": (112, 4),
    "goal_position": (116, 4), "moving": (122, 1), "present_current": (126, 2),
    "present_velocity": (128, 4), "present_position": (132, 4), "present_temperature": (146, 1),
}


@pytest.mark.parametrize("name, where", DOCUMENTED.items())
def test_documented_addresses(name, where):
    reg = X_SERIES_TABLE[name]
    assert (reg.address, reg.size) == where


def test_registers_do_not_overlap_and_eeprom_ends_at_torque_enable():
    regs = sorted(X_SERIES_TABLE.registers.values(), key=lambda r: r.address)
    assert all(a.end <= b.address for a, b in zip(regs, regs[1:]))
    assert X_SERIES_TABLE.eeprom_end == 64
    assert XM430_W350.model_number == 1020 and MODELS[1020] is XM430_W350


def test_ticks_and_radians():
    assert ticks_to_radians(2048) == 0.0
    assert ticks_to_radians(3072) == pytest.approx(math.pi / 2)
    assert radians_to_ticks(-math.pi / 2) == 1024
    for ticks in (0, 1, 2047, 4095):
        assert radians_to_ticks(ticks_to_radians(ticks)) == ticks


def test_signed_registers_round_trip():
    reg = X_SERIES_TABLE["present_velocity"]
    assert reg.decode(reg.encode(-5)) == -5


def test_hardware_error_names_and_unknown_model():
    assert hardware_error_names(0b100101) == ("input_voltage", "overheating", "overload")
    with pytest.raises(KeyError, match="1020"):
        model(9999)


@pytest.mark.parametrize("name", MANUAL_MODELS)
def test_each_models_table_has_its_manuals_numbers(name):
    number, current, (v_low, v_high, v_default), voltage = MANUAL_MODELS[name]
    spec = by_name(name)
    table = spec.table
    assert spec.model_number == number and model(number) is spec and spec.name == name
    regs = sorted(table.registers.values(), key=lambda r: r.address)
    assert all(a.end <= b.address for a, b in zip(regs, regs[1:])) and table.eeprom_end == 64
    # What every X-series model shares: the items the arm moves and reads by.
    for item in ("torque_enable", "operating_mode", "homing_offset", "min_position_limit", "goal_position",
                 "present_position"):
        assert (table[item].address, table[item].size) == (X_SERIES_TABLE[item].address, X_SERIES_TABLE[item].size)
    vel = table["velocity_limit"]
    assert (vel.rule.low, vel.rule.high, vel.default) == (v_low, v_high, v_default)
    assert (table["max_voltage_limit"].rule.low, table["max_voltage_limit"].rule.high) == voltage
    if current is None:
        assert not spec.has_current and spec.current_unit_ma is None
        assert not any(table.has(i) for i in ("current_limit", "goal_current", "present_current"))
        assert table["present_load"].address == 126 and 0 not in table["operating_mode"].rule.choices
    else:
        lim = table["current_limit"]
        assert (lim.rule.low, lim.rule.high, lim.default) == (*current, current[1])
        assert table["goal_current"].rule.within == "current_limit"


def test_what_only_some_models_have():
    assert by_name("XM540-W270").table["external_port_mode_1"].address == 56
    assert by_name("XL330-M288").table["pwm_slope"].address == 62
    assert by_name("XL330-M288").current_unit_ma == 1.0 and XM430_W350.current_unit_ma == 2.69
    assert by_name("XL330-M288").table["baud_rate"].rule.high == 6  # no 4.5 Mbps
    assert not XM430_W350.table.has("pwm_slope")


def test_units_convert_into_each_models_own():
    assert XM430_W350.velocity_units(math.radians(90.0)) == 65  # 15 rev/min / 0.229, rounded down
    assert XM430_W350.current_units(1.0) == 371 and by_name("XL330-M288").current_units(1.0) == 1000
    with pytest.raises(ValueError, match="XL430-W250 has no current control"):
        by_name("XL430-W250").current_units(1.0)
    assert XM430_W350.velocity_rad_s(65) == pytest.approx(65 * 0.229 * 2 * math.pi / 60)


def test_model_names_are_forgiving_in_case_and_refused_with_a_suggestion():
    assert by_name("xm540w270").name == "XM540-W270"
    with pytest.raises(KeyError, match=r"'XM540-W720'; did you mean XM540-W270\? allowed: XM430-W350, "):
        by_name("XM540-W720")


def test_a_variant_refuses_what_the_table_lacks_or_an_overlap():
    with pytest.raises(ValueError, match="no item nonsense"):
        X_SERIES_TABLE.variant(drop=("nonsense",))
    with pytest.raises(ValueError, match="overlaps led"):
        X_SERIES_TABLE.variant(add=(Register("x", 65, 1, "RW", "RAM"),))
