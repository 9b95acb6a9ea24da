"""The `[feetech]` section: the vendor's baud rates and id range, refused in one line naming the field."""

from __future__ import annotations

import pytest

from firmware_iface.feetech.memory_table import BAUD_RATES as VENDOR_BAUD_RATES
from hal.config_schema import ConfigError, validate
from hal.lab.feetech_options import BAUD_RATES, Options


def test_the_sections_rates_are_the_vendors_table():
    assert tuple(VENDOR_BAUD_RATES[i] for i in range(8)) == BAUD_RATES
    assert Options().baudrate == VENDOR_BAUD_RATES[0]  # the servos' factory setting


@pytest.mark.parametrize("section, key, says", [
    ({"baudrate": 19200}, "feetech.baudrate", "not a Feetech STS rate"),  # LeRobot's index 7, not the vendor's
    ({"ids": [1, 2, 3, 4, 5, 254]}, "feetech.ids", "254"),  # the broadcast id
])
def test_what_the_servos_cannot_do_is_refused_naming_the_field(section, key, says):
    with pytest.raises(ConfigError) as refused:
        validate(Options, section, "lab.toml", prefix="feetech")
    assert refused.value.key == key and says in str(refused.value)


def test_id_253_is_a_feetech_id():
    assert validate(Options, {"ids": [1, 2, 3, 4, 5, 253]}, "lab.toml", prefix="feetech").ids[-1] == 253
