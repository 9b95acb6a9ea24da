"""Bad configuration is refused before anything starts, naming the file, the key and what is allowed."""

import json
import subprocess
import sys
import tomllib

import pytest

from hal.config_schema import ConfigError
from pointing.setup.config import as_dict, config_hash, load, robot_spec
from pointing.setup.defaults import render_defaults

BAD = [
    ("unknown top-level key", "colour = 1\n", "colour", "unknown key"),
    ("unknown nested key", "[arm]\nlink_length_m = [0.1, 0.2]\n", "arm.link_length_m", "allowed: "),
    ("inverted limits", "[arm.limits_deg]\nj1 = [110, 30]\n", "arm.limits_deg.j1", "lower end must be below"),
    ("limits out of range", "[arm.limits_deg]\nj2 = [60, 200]\n", "arm.limits_deg.j2", "[0, 180]"),
    ("negative link length", "[arm]\nlink_lengths_m = [0.14, -0.2]\n", "arm.link_lengths_m", "(0, 5] m"),
    ("zero link length", "[arm]\nlink_lengths_m = [0.0, 0.2]\n", "arm.link_lengths_m", "(0, 5] m"),
    ("hue above 360", "[vision.hand]\nhue_deg = [15, 400]\n", "vision.hand.hue_deg", "[0, 360]"),
    ("hue negative", "[vision.object]\nhue_deg = [-5, 20]\n", "vision.object.hue_deg", "[0, 360]"),
    ("camera too small", "[camera]\nwidth_px = 0\n", "camera.width_px", "greater than or equal to 32"),
    ("camera impossible aspect", "[camera]\nwidth_px = 4000\nheight_px = 40\n", "camera", "between 0.25 and 4"),
    ("wrong type", "[camera]\nwidth_px = \"wide\"\n", "camera.width_px", "integer"),
    ("unknown backend", "backend = \"usb3\"\n", "backend", "sim"),
    ("unknown sim key", "[sim]\ncamera_hight_m = 1.0\n", "sim.camera_hight_m", "unknown key"),
    ("sim band inverted", "[sim]\nout_of_reach_m = [0.1, 0.05]\n", "sim.out_of_reach_m", "lower end must be below"),
    ("rest outside limits", "[rest]\npose_deg = [10, 70]\n", "rest.pose_deg", "outside arm.limits_deg.j1"),
    ("held active joint", "[arm.held_deg]\nj1 = 0\nj3 = 0\nj4 = 0\nj5 = 0\nj6 = 0\n", "arm.held_deg", "unknown j1"),
    ("held joint missing", "[arm.held_deg]\nj3 = 0\n", "arm.held_deg", "missing j4, j5, j6"),
    ("boolean for a number", "seed = true\n", "seed", "valid integer"),
    ("string for a number", "[safety]\nmax_speed_deg_s = \"90\"\n", "safety.max_speed_deg_s", "valid number"),
    ("nan for a number", "[safety]\nmax_speed_deg_s = nan\n", "safety.max_speed_deg_s", "finite"),
]


@pytest.mark.parametrize("label,text,key,allowed", BAD, ids=[b[0] for b in BAD])
def test_bad_config_is_refused_naming_file_key_and_what_is_allowed(tmp_path, label, text, key, allowed):
    path = tmp_path / "pointing.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {key}"), message
    assert allowed in message, message
    assert path.read_text() == text  # nothing we read is touched


def test_malformed_toml_is_refused_with_the_position(tmp_path):
    path = tmp_path / "pointing.toml"
    path.write_text("[arm\nlink_lengths_m = [0.1, 0.2]\n")
    with pytest.raises(ConfigError) as info:
        load(path)
    assert str(path) in str(info.value) and "malformed TOML" in str(info.value) and "line 1" in str(info.value)


def test_missing_and_binary_files_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load(tmp_path / "nope.toml")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="UTF-8"):
        load(binary)


@pytest.mark.parametrize("command", [["config", "--check"], ["look", "--config"]])
def test_cli_exits_2_with_one_line(tmp_path, command):
    path = tmp_path / "bad.toml"
    path.write_text("[arm.limits_deg]\nj1 = [110, 30]\n")
    done = subprocess.run([sys.executable, "-m", "pointing.cli", *command, str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{path}: arm.limits_deg.j1" in lines[0], done.stderr
    assert done.stdout == ""


def test_defaults_print_every_key_commented_and_read_back_unchanged(tmp_path):
    text = render_defaults()
    path = tmp_path / "pointing.toml"
    path.write_text(text)
    loaded = as_dict(load(path))
    assert {k: v for k, v in loaded.items() if k not in ("can", "serial", "feetech")} == as_dict(load(None))
    assert loaded["can"] == as_dict(load(None, {"backend": "can"}))["can"]
    for chain in ("serial", "feetech"):  # the lab's serial chains: a port no default gives
        with_port = tmp_path / "port.toml"
        with_port.write_text(f'backend = "{chain}"\n[{chain}]\nport = "/dev/serial/by-id/usb-FTDI-if00"\n')
        assert loaded[chain] == {k: v for k, v in as_dict(load(with_port))[chain].items() if k != "port"}
    assert config_hash(load(path)) == config_hash(load(None))  # the defaults, written out, change nothing
    parsed = tomllib.loads(text)
    assert set(parsed) >= {"backend", "seed", "arm", "safety", "camera", "vision", "rest", "pointing",
                           "sim", "can", "serial", "feetech"}
    assert {"dynamixel", "feetech", "cia402"} <= set(parsed["sim"])
    assert "camera" in parsed["can"] and "camera" in parsed["serial"] and "camera" in parsed["feetech"]
    for line in text.splitlines():
        if "=" in line and not line.startswith("#") and not line.startswith("j"):
            assert "  # " in line, f"uncommented key: {line}"
    assert "(paper)" in text and "(ours)" in text


def test_the_fixed_keys_and_units_are_where_the_architecture_says(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text("[arm]\nlink_lengths_m = [0.18, 0.22]\n[arm.limits_deg]\nj1 = [20, 120]\nj2 = [50, 180]\n"
                    "[pointing]\neye_offset_m = 0.40\nangle_tolerance_deg = 2\n[vision]\ncover_threshold_px = 8\n"
                    "[camera]\nwidth_px = 320\nheight_px = 240\n")
    spec = robot_spec(load(path))
    assert spec.arm.link_lengths == (0.18, 0.22)
    assert spec.arm.limits[0].lower == pytest.approx(0.349066, rel=1e-5)
    assert spec.pointing.eye_offset == 0.40
    assert (spec.camera.width, spec.camera.height) == (320, 240)


def test_hash_covers_only_what_differs_from_the_defaults(tmp_path) -> None:
    """A key added later with a default that keeps the old behaviour must not orphan old runs."""
    from pointing.setup.config import config_hash

    explicit = tmp_path / "explicit.toml"
    explicit.write_text("seed = 0\n[learner]\nepisodes = 30\n")
    changed = tmp_path / "changed.toml"
    changed.write_text("[learner]\nepisodes = 29\n")
    assert config_hash(load(explicit)) == config_hash(load(None))
    assert config_hash(load(changed)) != config_hash(load(None))


def test_a_run_recorded_with_the_retired_kalman_keys_at_their_defaults_still_loads(tmp_path):
    path = tmp_path / "config.toml"
    path.write_text("[vision]\ngate_px = 60.0\nprocess_noise_px = 4.0\nmeasurement_noise_px = 0.5\n")
    assert load(path, recorded=True) == load(None)
    with pytest.raises(ConfigError, match=r"vision.gate_px: unknown key"):
        load(path)  # a user's own file: the key is gone


def test_a_run_recorded_with_a_retired_key_changed_is_refused_naming_it(tmp_path):
    path = tmp_path / "config.toml"
    path.write_text("[vision]\ngate_px = 30.0\n")
    with pytest.raises(ConfigError, match=r"vision.gate_px: = 30.0 was recorded by an earlier build"):
        load(path, recorded=True)


def test_config_check_prints_the_resolved_backend_section(tmp_path):
    path = tmp_path / "pointing.toml"
    path.write_text('backend = "serial-emu"\n[sim.dynamixel]\ndrop_p = 0.05\n')
    done = subprocess.run([sys.executable, "-m", "pointing.cli", "config", "--check", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    resolved = json.loads(done.stdout)["config"]["sim"]
    assert resolved["dynamixel"]["drop_p"] == 0.05 and resolved["dynamixel"]["timeout_s"] == 0.05
    assert resolved["camera_height_m"] == 1.0  # a default the file left out, shown resolved


def test_every_backend_section_a_file_has_is_checked_whatever_the_backend(tmp_path):
    path = tmp_path / "pointing.toml"
    path.write_text('[serial]\nbaudrate = 9600\n')  # backend is sim, and [serial] is still checked
    with pytest.raises(ConfigError, match=r"serial.baudrate"):
        load(path)


def test_a_run_recorded_before_a_default_changed_keeps_its_checkpoints_hash(tmp_path):
    import tomli_w

    from pointing.setup.config import FORMER_DEFAULTS, accepted_hashes

    # What a run of the defaults recorded before departure 11: its config.toml is resolved, so
    # it holds the former defaults, which that build's hash left out.
    tables: dict = {}
    for (table, key), value in FORMER_DEFAULTS.items():
        tables.setdefault(table, {})[key] = value
    recorded = tmp_path / "config.toml"
    recorded.write_text(tomli_w.dumps(tables))
    then = load(recorded)
    assert config_hash(then) != config_hash(load(None))  # another config today
    assert config_hash(load(None)) in accepted_hashes(then)  # the hash its checkpoints carry
    # a value the run did set is still told apart
    tables["learner"]["episodes"] = 5
    other = tmp_path / "other.toml"
    other.write_text(tomli_w.dumps(tables))
    assert config_hash(load(None)) not in accepted_hashes(load(other))
    assert config_hash(load(None, {"learner": {"episodes": 5}})) in accepted_hashes(load(other))
