"""The strict reader every file goes through: no coercion, bounded size and depth, short lines."""

from __future__ import annotations

import pytest

from hal.config_schema import MAX_FILE_BYTES, MESSAGE_CHARS, ConfigError, read_toml, shorten
from pointing.setup.config import load


def _write(tmp_path, text: str):
    path = tmp_path / "pointing.toml"
    path.write_text(text)
    return path


def test_a_partial_nested_table_keeps_the_defaults_of_the_keys_it_leaves_out(tmp_path):
    config = load(_write(tmp_path, "[vision.hand]\nsaturation_min = 0.5\n"))
    assert config.vision.hand.saturation_min == 0.5
    assert config.vision.hand.hue_deg == load(None).vision.hand.hue_deg


def test_a_whole_number_is_a_valid_float_and_an_array_a_valid_tuple(tmp_path):
    config = load(_write(tmp_path, "[safety]\nmax_speed_deg_s = 45\n[arm]\nlink_lengths_m = [0.15, 0.2]\n"))
    assert config.safety.max_speed_deg_s == 45.0 and config.arm.link_lengths_m == (0.15, 0.2)


def test_a_date_where_a_number_belongs_is_refused_naming_the_key(tmp_path):
    with pytest.raises(ConfigError, match=r"seed: Input should be a valid integer"):
        load(_write(tmp_path, "seed = 2026-12-15\n"))


def test_very_deep_nesting_is_refused_in_one_line(tmp_path):
    path = _write(tmp_path, "x = " + "[" * 3000 + "]" * 3000 + "\n")
    with pytest.raises(ConfigError, match="nested deeper than") as caught:
        read_toml(path)
    assert len(str(caught.value)) <= MESSAGE_CHARS and "\n" not in str(caught.value)


def test_moderate_nesting_past_any_schema_is_refused_before_validation(tmp_path):
    path = _write(tmp_path, "[arm]\nlink_lengths_m = " + "[" * 12 + "1" + "]" * 12 + "\n")
    with pytest.raises(ConfigError, match=r"arm.link_lengths_m: nested deeper than"):
        load(path)


def test_a_file_too_large_is_refused_before_it_is_parsed(tmp_path):
    path = tmp_path / "big.toml"
    path.write_text("# " + "x" * MAX_FILE_BYTES + "\n")
    with pytest.raises(ConfigError, match="too large"):
        read_toml(path)


def test_an_enormous_array_is_not_echoed_whole(tmp_path):
    path = _write(tmp_path, "[learner]\ninput_box_px = [" + ", ".join(["1.0"] * 20000) + "]\n")
    with pytest.raises(ConfigError) as caught:
        load(path)
    line = str(caught.value)
    assert line.startswith(f"{path}: learner.input_box_px: ") and len(line) <= MESSAGE_CHARS


def test_shorten_keeps_short_lines_and_cuts_long_ones_to_the_limit():
    assert shorten("a  b\nc") == "a b c"
    long = shorten("x" * 1000)
    assert len(long) == MESSAGE_CHARS and long.endswith("(shortened)")
