"""Every overlay laid over a config file keeps each backend section whole.

A flag (`--episodes`, `--seed`, `--backend`), a calibration (`calibrated.apply`, with the zero
offsets it leaves for the file), a replay's `--config` and the resume check all derive a config
from the file's; the result differs from the file's own in exactly the keys overlaid. An
overlay that dumped the sections without their defaults lost a camera table's `kind`, so
`run --episodes` refused a `[serial.camera]` that `config --check` took.
"""

from __future__ import annotations

import hashlib
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import tomli_w

from calibration import calfile
from calibration.schema import (
    Calibration,
    ColourCal,
    CoverCal,
    EyeCal,
    JointLimitsCal,
    RestCal,
    WorkspaceCal,
    ZeroCal,
    ZeroJointCal,
)
from hal.config_schema import ConfigError
from hal.lab.camera_options import FileCameraOptions
from hal.registry import BACKENDS, backend
from pointing.cli.main import main
from pointing.run import figures
from pointing.run.directory import RunDirectory
from pointing.run.replay import _changed
from pointing.setup.calibrated import MOVING, ZERO_OFFSETS, apply
from pointing.setup.config import Config, as_dict, config_hash, derive, load, section_defaults
from tests.pointing.run_helpers import quick_run

# Each backend section with values away from its defaults, a camera table of either kind.
SIM = {"camera_height_m": 1.2,
       "dynamixel": {"zero_offset_ticks": [1000, 700, 2048, 2048, 2048, 2048], "drop_p": 0.01},
       "cia402": {"zero_offset_counts": [10, -20, 0, 0, 0, 0], "sdo_drop_rate": 0.01}}
USB = {"kind": "usb", "device": "/dev/video0", "fps": 15.0}
RECORDING = {"kind": "file", "path": "session.mp4", "loop": True}
SERIAL = {"port": "/dev/serial/by-id/usb-FTDI-if00", "baudrate": 1000000}  # the port has no default
CAN = {"interface": "socketcan", "channel": "can0", "bitrate": 500000}

FILES: dict[str, dict[str, Any]] = {
    "sim": {"backend": "sim", "sim": SIM},
    "serial-emu": {"backend": "serial-emu", "sim": SIM},
    "can-emu": {"backend": "can-emu", "sim": SIM},
    "serial-usb": {"backend": "serial", "serial": {**SERIAL, "camera": USB}},
    "serial-file": {"backend": "serial", "serial": {**SERIAL, "camera": RECORDING}},
    "can-usb": {"backend": "can", "can": {**CAN, "camera": USB}},
    "can-file": {"backend": "can", "can": {**CAN, "camera": RECORDING}},
    # the report's file: a simulated backend, the lab's serial section beside it
    "serial-emu-beside-serial": {"backend": "serial-emu", "serial": {
        "port": "/dev/ttyUSB0", "camera": {"kind": "usb", "device": "/dev/video0"}}},
    "every-section": {"backend": "sim", "sim": SIM, "serial": {**SERIAL, "camera": RECORDING},
                      "can": {**CAN, "camera": USB}},
}

J2_ZERO = 710  # homing's offset for J2, left for the file: unlike every file's and default's


def _with_episodes(config: Config, episodes: int) -> Config:
    """What `run --episodes N` lays over its config (the command line itself is tested below)."""
    return derive(config, {"learner": {"episodes": episodes}}, "--episodes")


def _write(path: Path, tables: dict[str, Any]) -> Path:
    path.write_text(tomli_w.dumps(tables))
    return path


@pytest.fixture(params=sorted(FILES))
def config_file(request: pytest.FixtureRequest, tmp_path: Path) -> Path:
    return _write(tmp_path / f"{request.param}.toml", FILES[request.param])


_ABSENT = object()


def _flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, dict) and value:
            flat.update(_flat(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _differing(before: Config, after: Config) -> set[str]:
    """The dotted keys whose values differ between the two configs' recorded forms."""
    a, b = _flat(as_dict(before)), _flat(as_dict(after))
    return {key for key in a.keys() | b.keys() if a.get(key, _ABSENT) != b.get(key, _ABSENT)}


def _sections_at_defaults_in_one(before: Config, after: Config) -> set[str]:
    """The keys of backend sections that only one of the two has, asserted to be at their
    defaults there: the section of a backend configured in one of them, not the file's."""
    a, b = as_dict(before), as_dict(after)
    keys: set[str] = set()
    for name, options in section_defaults().items():
        if (name in a) != (name in b):
            assert (a.get(name) or b.get(name)) == options.model_dump(mode="json", exclude_none=True), name
            keys |= set(_flat({name: a.get(name) or b.get(name)}))
    return keys


def _calibration(backend_name: str) -> Calibration:
    """A calibration with every measurement away from the defaults; zero offsets for the file
    (J2's, J1's in the device) on a backend that has them."""
    zero = ZeroCal(joints={
        "j1": ZeroJointCal(raw_before=1100, offset=1030, where="Homing Offset (address 20)", in_device=True),
        "j2": ZeroJointCal(raw_before=2770, offset=J2_ZERO, where="calibration file", in_device=False)})
    return Calibration(
        created="2026-12-24T10:00:00+00:00", devices={"backend": backend_name},
        zero=zero if backend_name in ZERO_OFFSETS else None,
        limits=JointLimitsCal(j1_deg=(35.0, 108.0), j2_deg=(62.0, 180.0)),
        hand=ColourCal(hue_deg=(20.0, 40.0), saturation_min=0.5, value_min=0.4, region_px=(300.0, 200.0), area_px=80),
        object=ColourCal(hue_deg=(300.0, 345.0), saturation_min=0.5, value_min=0.4, region_px=(400.0, 100.0),
                         area_px=60),
        workspace=WorkspaceCal(box_px=(100.0, 80.0, 540.0, 400.0),
                               plane_to_image=((0.0, -1000.0, 320.0), (-1000.0, 0.0, 400.0), (0.0, 0.0, 1.0)),
                               residual_px=0.4, poses=9),
        rest=RestCal(pose_deg=(100.0, 75.0), hand_px=(320.0, 240.0), radius_px=20.0),
        eye=EyeCal(offset_m=0.3),
        cover=CoverCal(threshold_px=8.0),
    )


COLOUR_KEYS = ("hue_deg", "saturation_min", "value_min")
MEASURED = {"arm.limits_deg.j1", "arm.limits_deg.j2", "learner.input_box_px", "learner.eye_px", "rest.pose_deg",
            "rest.radius_px", "pointing.eye_offset_m", "vision.cover_threshold_px",
            *(f"vision.{ball}.{key}" for ball in ("hand", "object") for key in COLOUR_KEYS)}


def _zero_key(config: Config) -> str | None:
    path = ZERO_OFFSETS.get(config.backend)
    return None if path is None else ".".join((backend(config.backend).section, *path))


# --- derive itself -----------------------------------------------------------------------------------------


def test_deriving_nothing_changes_nothing(config_file: Path) -> None:
    config = load(config_file)
    derived = derive(config, {}, "nothing")
    assert as_dict(derived) == as_dict(config) and config_hash(derived) == config_hash(config)


def test_backend_sections_at_their_defaults_stay_out_of_the_hash() -> None:
    nothing_set = hashlib.sha256(b"{}").hexdigest()
    assert config_hash(Config()) == config_hash(load(None)) == config_hash(derive(load(None), {}, "x")) == nothing_set
    switched = derive(load(None), {"backend": "can"}, "--backend")  # [sim] stays, [can] joins, both at defaults
    assert {"sim", "can"} <= set(as_dict(switched))
    assert config_hash(switched) == config_hash(load(None, {"backend": "can"})) == \
        hashlib.sha256(b'{"backend":"can"}').hexdigest()


@pytest.mark.parametrize("name", sorted(BACKENDS))
def test_a_config_built_in_code_has_its_section_whole_and_reading_it_writes_nothing(name: str) -> None:
    config = Config(backend=name)
    before = as_dict(config)
    section = backend(name).section
    assert config.backend_options == section_defaults()[section]
    assert as_dict(config) == before and section in before


def test_a_camera_table_of_its_own_kind_changes_key_by_key_and_of_another_kind_replaces_it(tmp_path: Path) -> None:
    config = load(_write(tmp_path / "lab.toml", FILES["serial-usb"]))
    camera = config.backend_options.camera
    faster = derive(config, {"serial": {"camera": {"fps": 60.0}}}, "F")
    assert faster.backend_options.camera == camera.model_copy(update={"fps": 60.0})
    recorded = derive(config, {"serial": {"camera": {"kind": "file", "path": "run.mp4"}}}, "F")
    assert recorded.backend_options.camera == FileCameraOptions(path="run.mp4")
    assert _differing(config, faster) == {"serial.camera.fps"}


REFUSED = [
    ({"learner": {"episodes": 0}}, "learner.episodes"),
    ({"serial": {"camera": {"kind": "file"}}}, "serial.camera.file.path"),
    ({"can": {"camera": {"kind": "usb", "fourcc": "MJPEG"}}}, "can.camera.usb.fourcc"),
    ({"sim": {"dynamixel": {"zero_offset_ticks": [5000, 0, 0, 0, 0, 0]}}}, "sim.dynamixel.zero_offset_ticks"),
    ({"sim": {"physics_hz": 240}}, "sim.physics_hz"),  # 2.4 physics steps per control period
    ({"backend": "serial"}, "serial.port"),  # no [serial] port: the serial backend cannot open
    ({"vision": {"hue": [1, 2]}}, "vision.hue"),
]


@pytest.mark.parametrize("changes, key", REFUSED, ids=[key for _, key in REFUSED])
def test_a_change_the_schema_refuses_names_the_source_and_the_field(changes: dict[str, Any], key: str) -> None:
    with pytest.raises(ConfigError) as err:
        derive(load(None), changes, "--flag")
    assert (err.value.source, err.value.key) == ("--flag", key)


def test_a_recorded_run_off_the_physics_steps_derives_as_it_ran_until_a_change_touches_them(tmp_path: Path) -> None:
    recorded = load(_write(tmp_path / "config.toml", {"sim": {"physics_hz": 240}}), recorded=True)
    assert derive(recorded, {"learner": {"episodes": 3}}, "--episodes").backend_options.physics_hz == 240
    with pytest.raises(ConfigError, match=r"^F: sim\.physics_hz: = 240 with safety\.control_period_s = 0\.02"):
        derive(recorded, {"safety": {"control_period_s": 0.02}}, "F")


# --- each overlay keeps every backend section whole ------------------------------------------------------

OverlayFn = Callable[[Path], Config]


def _replay_file(path: Path) -> Config:
    """A replay's `--config F`: F's tables over the run's own config."""
    return _changed(load(path), _write(path.with_name("F.toml"), {"seed": 5, "learner": {"episodes": 7}}))


OVERLAYS: dict[str, tuple[OverlayFn, set[str]]] = {
    "--episodes": (lambda path: _with_episodes(load(path), 7), {"learner.episodes"}),
    "--seed": (lambda path: load(path, {"seed": 5}), {"seed"}),
    "seed derived": (lambda path: derive(load(path), {"seed": 5}, "--seed"), {"seed"}),
    "--seed --episodes": (lambda path: _with_episodes(load(path, {"seed": 5}), 7), {"seed", "learner.episodes"}),
    "replay --config": (_replay_file, {"seed", "learner.episodes"}),
}


@pytest.mark.parametrize("overlay", sorted(OVERLAYS))
def test_a_flag_changes_only_its_own_key(config_file: Path, overlay: str) -> None:
    overlaid, keys = OVERLAYS[overlay]
    assert _differing(load(config_file), overlaid(config_file)) == keys


@pytest.mark.parametrize("name", sorted(BACKENDS))
def test_backend_flag_changes_only_the_backend(config_file: Path, name: str) -> None:
    config = load(config_file)
    section = BACKENDS[name].section
    unset = getattr(BACKENDS[name].options_model(), "unset_required", dict)()  # keys no default gives
    if unset and section not in as_dict(config):
        for refused in (lambda: load(config_file, {"backend": name}), lambda: derive(config, {"backend": name}, "F")):
            with pytest.raises(ConfigError) as err:
                refused()
            assert err.value.key == f"{section}.{next(iter(unset))}"
        return
    flagged, derived = load(config_file, {"backend": name}), derive(config, {"backend": name}, "--backend")
    for overlaid in (flagged, derived):
        changed = _differing(config, overlaid) - _sections_at_defaults_in_one(config, overlaid)
        assert changed == ({"backend"} if name != config.backend else set())
    assert config_hash(flagged) == config_hash(derived)


def test_a_calibration_changes_its_measurements_and_the_zero_offsets_left_for_the_file(config_file: Path) -> None:
    config = load(config_file)
    applied = apply(config, _calibration(config.backend), "cal.toml")
    zero = _zero_key(config)
    assert _differing(config, applied) == MEASURED | ({zero} if zero else set())
    if zero is not None:  # J2's offset from the file, J1's (in the device) and the held joints' as they were
        before, after = _flat(as_dict(config))[zero], _flat(as_dict(applied))[zero]
        moved = MOVING.index("j2")
        assert after[moved] == J2_ZERO and after[:moved] + after[moved + 1:] == before[:moved] + before[moved + 1:]


def test_zero_offsets_for_a_backend_without_any_are_refused(tmp_path: Path) -> None:
    config = load(_write(tmp_path / "sim.toml", FILES["sim"]))
    with pytest.raises(ConfigError) as err:
        apply(config, _calibration("serial-emu"), "cal.toml")
    assert (err.value.source, err.value.key) == ("cal.toml", "zero")


def _finished_run(path: Path, config: Config, calibration: Path) -> Path:
    """A run directory as `run` leaves it, finished: a resume checks its options, then stops."""
    directory = RunDirectory(path)
    directory.create(config, calibration)
    directory.write_metrics({"finished": True})
    directory.figures.mkdir()
    for name in figures.missing(directory.figures):  # drawn, as a finished run has them
        (directory.figures / name).write_bytes(b"")
    directory.release()
    return path


def test_resume_check_takes_the_options_the_run_started_with(
    config_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cal = tmp_path / "calibration.toml"
    config = load(config_file)
    calfile.write(cal, _calibration(config.backend))
    started = apply(_with_episodes(config, 7), calfile.read(cal), str(cal))  # as `run` starts a new one
    run = _finished_run(tmp_path / "run", started, cal)
    given = ["--config", str(config_file), "--episodes", "7", "--calibration", str(cal)]
    assert main(["run", "--resume", str(run), *given]) == 0, capsys.readouterr().err
    assert main(["run", "--resume", str(run), "--episodes", "7"]) == 0, capsys.readouterr().err  # its own config.toml
    capsys.readouterr()
    assert main(["run", "--resume", str(run), *given, "--seed", "5"]) == 2
    assert "the options given differ from the run's own config.toml" in capsys.readouterr().err


# --- the reported failure, through the command line -------------------------------------------------------

QUICK = tomllib.loads(quick_run(3, evaluation="reach_targets = 0\npoint_targets = 0\n", record="enabled = false\n"))


@pytest.mark.slow
def test_run_with_a_serial_camera_table_gets_past_the_episodes_flag(tmp_path: Path) -> None:
    lab = _write(tmp_path / "lab.toml", {**QUICK, **FILES["serial-emu-beside-serial"]})
    out = tmp_path / "run"
    assert main(["run", "--config", str(lab), "--backend", "sim", "--episodes", "1", "--out", str(out)]) == 0
    assert (out / "metrics.json").is_file()


@pytest.mark.slow
def test_run_with_a_serial_camera_table_gets_past_a_calibration(tmp_path: Path) -> None:
    lab = _write(tmp_path / "lab.toml", {**QUICK, **FILES["serial-emu-beside-serial"]})
    cal = tmp_path / "calibration.toml"
    calfile.write(cal, Calibration(created="2026-12-24T10:00:00+00:00", devices={"backend": "sim"},
                                   limits=JointLimitsCal(j1_deg=(30.0, 110.0), j2_deg=(60.0, 180.0)),
                                   cover=CoverCal(threshold_px=9.0)))
    out = tmp_path / "run"
    argv = ["run", "--config", str(lab), "--backend", "sim", "--episodes", "1", "--calibration", str(cal),
            "--accept-calibration", "--out", str(out)]
    assert main(argv) == 0
    assert (out / "metrics.json").is_file()
