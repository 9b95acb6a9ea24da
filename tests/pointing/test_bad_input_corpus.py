"""A corpus of bad inputs, each met at the command line as a user would meet it.

Every case must end with exit status 2 and exactly one line on stderr, of at most 300
characters after the `pointing: ` prefix, that names the file, flag or path at fault; and it
must leave every file it was given byte for byte as it was. The commands run in this process
(`pointing.cli.main.main`), so the corpus stays fast enough for the suite.
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
import tarfile
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from hal.config_schema import MESSAGE_CHARS
from pointing.cli.main import main

DATA = Path(__file__).parent / "data"
OLD_RUN = DATA / "old-build-6d007b5-run.tar.gz"

# --- configs: (label, TOML text, what the one line must name) --------------------------------

CONFIGS: list[tuple[str, str, str]] = [
    ("unknown top-level key", "sed = 3\n", "sed"),
    ("unknown table", "[armm]\nx = 1\n", "armm"),
    ("unknown nested key", "[arm]\nlink_length_m = [0.1, 0.2]\n", "arm.link_length_m"),
    ("unknown key in [vision.hand]", "[vision.hand]\nhue = [1, 2]\n", "vision.hand.hue"),
    ("seed negative", "seed = -1\n", "seed"),
    ("seed too large", "seed = 4294967296\n", "seed"),
    ("seed boolean", "seed = true\n", "seed"),
    ("seed string", 'seed = "3"\n', "seed"),
    ("seed float", "seed = 3.0\n", "seed"),
    ("seed date", "seed = 2026-12-15\n", "seed"),
    ("seed array", "seed = [3]\n", "seed"),
    ("backend unknown", 'backend = "usb3"\n', "backend"),
    ("backend number", "backend = 3\n", "backend"),
    ("link length zero", "[arm]\nlink_lengths_m = [0.0, 0.2]\n", "arm.link_lengths_m"),
    ("link length huge", "[arm]\nlink_lengths_m = [0.1, 50]\n", "arm.link_lengths_m"),
    ("one link length", "[arm]\nlink_lengths_m = [0.1]\n", "arm.link_lengths_m"),
    ("three link lengths", "[arm]\nlink_lengths_m = [0.1, 0.2, 0.3]\n", "arm.link_lengths_m"),
    ("link length string", '[arm]\nlink_lengths_m = ["0.1", 0.2]\n', "arm.link_lengths_m"),
    ("plane height negative", "[arm]\nplane_height_m = -0.1\n", "arm.plane_height_m"),
    ("j1 inverted", "[arm.limits_deg]\nj1 = [110, 30]\n", "arm.limits_deg.j1"),
    ("j1 equal ends", "[arm.limits_deg]\nj1 = [30, 30]\n", "arm.limits_deg.j1"),
    ("j1 out of range", "[arm.limits_deg]\nj1 = [-200, 30]\n", "arm.limits_deg.j1"),
    ("j2 past straight", "[arm.limits_deg]\nj2 = [60, 190]\n", "arm.limits_deg.j2"),
    ("j2 nan", "[arm.limits_deg]\nj2 = [60, nan]\n", "arm.limits_deg.j2"),
    ("held j1", "[arm.held_deg]\nj1 = 0\nj3 = 0\nj4 = 0\nj5 = 0\nj6 = 0\n", "arm.held_deg"),
    ("held j7", "[arm.held_deg]\nj3 = 0\nj4 = 0\nj5 = 0\nj6 = 0\nj7 = 0\n", "arm.held_deg"),
    ("held missing", "[arm.held_deg]\nj3 = 0\n", "arm.held_deg"),
    ("held out of range", "[arm.held_deg]\nj3 = 400\nj4 = 0\nj5 = 0\nj6 = 0\n", "arm.held_deg"),
    ("held boolean", "[arm.held_deg]\nj3 = true\nj4 = 0\nj5 = 0\nj6 = 0\n", "arm.held_deg.j3"),
    ("speed zero", "[safety]\nmax_speed_deg_s = 0\n", "safety.max_speed_deg_s"),
    ("speed infinite", "[safety]\nmax_speed_deg_s = inf\n", "safety.max_speed_deg_s"),
    ("speed string", '[safety]\nmax_speed_deg_s = "fast"\n', "safety.max_speed_deg_s"),
    ("watchdog too long", "[safety]\nwatchdog_s = 1000\n", "safety.watchdog_s"),
    ("period zero", "[safety]\ncontrol_period_s = 0\n", "safety.control_period_s"),
    ("tolerance negative", "[safety]\narrival_tolerance_deg = -1\n", "safety.arrival_tolerance_deg"),
    ("camera width small", "[camera]\nwidth_px = 0\n", "camera.width_px"),
    ("camera width float", "[camera]\nwidth_px = 640.5\n", "camera.width_px"),
    ("camera aspect", "[camera]\nwidth_px = 4000\nheight_px = 40\n", "camera"),
    ("frame age zero", "[camera]\nmax_frame_age_s = 0\n", "camera.max_frame_age_s"),
    ("hue above 360", "[vision.hand]\nhue_deg = [15, 400]\n", "vision.hand.hue_deg"),
    ("hue empty", "[vision.object]\nhue_deg = [20, 20]\n", "vision.object.hue_deg"),
    ("saturation above 1", "[vision.hand]\nsaturation_min = 1.5\n", "vision.hand.saturation_min"),
    ("kernel even", "[vision]\nkernel_px = 4\n", "vision.kernel_px"),
    ("area zero", "[vision]\nmin_area_px = 0\n", "vision.min_area_px"),
    ("cover zero", "[vision]\ncover_threshold_px = 0\n", "vision.cover_threshold_px"),
    ("retired kalman key in a user's file", "[vision]\ngate_px = 60.0\n", "vision.gate_px"),
    ("rest outside limits", "[rest]\npose_deg = [10, 70]\n", "rest.pose_deg"),
    ("rest radius zero", "[rest]\nradius_px = 0\n", "rest.radius_px"),
    ("eye offset zero", "[pointing]\neye_offset_m = 0\n", "pointing.eye_offset_m"),
    ("angle tolerance huge", "[pointing]\nangle_tolerance_deg = 90\n", "pointing.angle_tolerance_deg"),
    ("episodes zero", "[learner]\nepisodes = 0\n", "learner.episodes"),
    ("episodes past bound", "[learner]\nepisodes = 5000\n", "learner.episodes"),
    ("novelty unknown", '[learner]\nbabbling_novelty = "maybe"\n', "learner.babbling_novelty"),
    ("line span inverted", "[learner]\nline_span = [2.0, 0.5]\n", "learner.line_span"),
    ("eye px one number", "[learner]\neye_px = [3.0]\n", "learner.eye_px"),
    ("box inverted", "[learner]\ninput_box_px = [10, 10, 5, 20]\n", "learner.input_box_px"),
    ("box outside image", "[learner]\ninput_box_px = [0, 0, 700, 400]\n", "learner.input_box_px"),
    ("e3 floor above start", "[learner.mran]\ne3_min = 0.5\n", "learner.mran"),
    ("mran window zero", "[learner.mran]\nwindow = 0\n", "learner.mran.window"),
    ("gamma one", "[learner.attempt]\ngamma = 1.0\n", "learner.attempt.gamma"),
    ("rings not increasing", "[learner.attempt]\nring_edges_px = [10, 5]\n", "learner.attempt.ring_edges_px"),
    ("eval seed negative", "[evaluation]\nseed = -5\n", "evaluation.seed"),
    ("sim unknown key", "[sim]\ncamera_hight_m = 1.0\n", "sim.camera_hight_m"),
    ("sim band inverted", "[sim]\nout_of_reach_m = [0.1, 0.05]\n", "sim.out_of_reach_m"),
    ("sim physics rate", "[sim]\nphysics_hz = 10\n", "sim.physics_hz"),
    ("sim dynamixel drop", "[sim.dynamixel]\ndrop_p = 0.9\n", "sim.dynamixel.drop_p"),
    ("sim cia402 unknown", "[sim.cia402]\nsdo_drop = 0.1\n", "sim.cia402.sdo_drop"),
    ("serial baudrate", "[serial]\nbaudrate = 9600\n", "serial.baudrate"),
    ("serial duplicate ids", "[serial]\nids = [1, 1, 3, 4, 5, 6]\n", "serial.ids"),
    ("serial camera kind", '[serial.camera]\nkind = "gopro"\n', "serial.camera"),
    ("can table not a table", "can = 3\n", "can"),
    ("deep nesting", "[arm]\nlink_lengths_m = " + "[" * 12 + "1" + "]" * 12 + "\n", "arm.link_lengths_m"),
    ("very deep nesting", "x = " + "[" * 3000 + "]" * 3000 + "\n", "config.toml"),
    ("enormous array", "[learner]\ninput_box_px = [" + ", ".join(["1.0"] * 20000) + "]\n",
     "learner.input_box_px"),
    ("broken TOML", "[arm\nx = 1\n", "malformed TOML"),
    ("duplicate key", "seed = 1\nseed = 2\n", "malformed TOML"),
]


@pytest.mark.parametrize(("label", "text", "name"), CONFIGS, ids=[c[0] for c in CONFIGS])
def test_a_bad_config_is_refused_in_one_line(tmp_path, capsys, label, text, name):
    path = tmp_path / "config.toml"
    path.write_text(text)
    _refused(tmp_path, capsys, ["config", "--check", str(path)], [str(path), name])


def test_a_binary_config_is_refused(tmp_path, capsys):
    path = tmp_path / "config.toml"
    path.write_bytes(bytes(range(256)) * 8)
    _refused(tmp_path, capsys, ["config", "--check", str(path)], [str(path), "UTF-8"])


def test_a_config_too_large_is_refused_before_it_is_read(tmp_path, capsys):
    path = tmp_path / "config.toml"
    path.write_text("# " + "x" * (2 << 20))
    _refused(tmp_path, capsys, ["config", "--check", str(path)], [str(path), "too large"])


# --- the command line -------------------------------------------------------------------------

FLAGS: list[tuple[str, list[str], str]] = [
    ("seed negative", ["run", "--seed", "-1"], "--seed"),
    ("seed words", ["run", "--seed", "three"], "--seed"),
    ("seed too large", ["run", "--seed", "99999999999"], "--seed"),
    ("episodes zero", ["run", "--episodes", "0"], "--episodes"),
    ("episodes past bound", ["run", "--episodes", "1001"], "--episodes"),
    ("episodes fraction", ["run", "--episodes", "2.5"], "--episodes"),
    ("backend unknown", ["run", "--backend", "usb"], "--backend"),
    ("no command", [], "command"),
    ("unknown command", ["fly"], "fly"),
    ("unknown flag", ["run", "--sed", "3"], "--sed"),
    ("evaluate targets negative", ["evaluate", "x", "--reach-targets", "-1"], "--reach-targets"),
    ("evaluate seed words", ["evaluate", "x", "--seed", "abc"], "--seed"),
    ("look pose nan", ["look", "--pose", "nan", "70"], "--pose"),
    ("look pose inf", ["look", "--pose", "90", "inf"], "--pose"),
    ("look pose one number", ["look", "--pose", "90"], "--pose"),
    ("look object words", ["look", "--object", "left", "0.3"], "--object"),
    ("config both", ["config", "--defaults", "--check", "x"], "--check"),
    ("config neither", ["config"], "--defaults"),
    ("emulate ids repeated", ["emulate", "dynamixel", "--ids", "1,1"], "--ids"),
    ("emulate ids out of range", ["emulate", "dynamixel", "--ids", "0-300"], "--ids"),
    ("emulate cia402 without channel", ["emulate", "cia402", "--interface", "virtual"], "--channel"),
    ("calibrate unknown step", ["calibrate", "--steps", "hue,bogus"], "--steps"),
    ("calibrate rehash alone", ["calibrate", "--rehash"], "--rehash"),
]


@pytest.mark.parametrize(("label", "argv", "name"), FLAGS, ids=[f[0] for f in FLAGS])
def test_a_bad_flag_is_refused_in_one_line(tmp_path, capsys, label, argv, name):
    _refused(tmp_path, capsys, argv, [name])


PATHS: list[tuple[str, Callable[[Path], list[str]], str]] = [
    ("config missing", lambda d: ["run", "--config", str(d / "nope.toml")], "nope.toml"),
    ("config a directory", lambda d: ["config", "--check", str(d)], str(Path("/"))),
    ("out empty", lambda d: ["run", "--out", ""], "--out"),
    ("out a file", lambda d: ["run", "--out", str(_file(d, "f.txt"))], "f.txt"),
    ("resume nothing", lambda d: ["run", "--resume", str(d / "none")], "none"),
    ("resume a file", lambda d: ["run", "--resume", str(_file(d, "f.txt"))], "f.txt"),
    ("resume an empty folder", lambda d: ["run", "--resume", str(_folder(d, "empty"))], "empty"),
    ("evaluate nothing", lambda d: ["evaluate", str(d / "none")], "none"),
    ("plots nothing", lambda d: ["plots", str(d / "none")], "metrics.json"),
    ("calibration missing", lambda d: ["run", "--calibration", str(d / "cal.toml"), "--out", str(d / "r")],
     "cal.toml"),
    ("calibrate check missing", lambda d: ["calibrate", "--check", str(d / "cal.toml")], "cal.toml"),
]


@pytest.mark.parametrize(("label", "build", "name"), PATHS, ids=[p[0] for p in PATHS])
def test_a_bad_path_is_refused_in_one_line(tmp_path, capsys, label, build, name):
    argv = build(tmp_path)
    _refused(tmp_path, capsys, argv, [name])
    assert not (tmp_path / "r").exists()


# --- calibration files ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def calibration(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cal") / "calibration.toml"
    assert main(["calibrate", "--backend", "sim", "--auto", "--out", str(path)]) == 0
    return path


CALIBRATIONS: list[tuple[str, Callable[[str], str], str]] = [
    ("edited by hand", lambda t: t.replace("area_px = 1110", "area_px = 1111", 1), "sha256"),
    ("hash removed", lambda t: "\n".join(x for x in t.splitlines() if not x.startswith("sha256")), "sha256"),
    ("schema from the future", lambda t: t.replace("schema_version = 1", "schema_version = 9"), "schema_version"),
    ("unknown section", lambda t: t + "\n[bogus]\nx = 1\n", "bogus"),
    ("hue out of range", lambda t: t.replace("hue_deg = [\n    23.2,", "hue_deg = [\n    400.0,", 1),
     "hand.hue_deg"),
    ("saturation a string", lambda t: t.replace("saturation_min = 0.5", 'saturation_min = "0.5"', 1),
     "hand.saturation_min"),
    ("devices not a table", lambda t: t.replace("[devices]", "devices = 3\n[devices_x]", 1), "devices"),
    ("broken TOML", lambda t: t.replace("[camera]", "[camera", 1), "malformed TOML"),
    ("empty file", lambda t: "", "calibration.toml"),
    ("binary", lambda t: "\x00\x01\x02", "calibration.toml"),
]


@pytest.mark.parametrize(("label", "mutate", "name"), CALIBRATIONS, ids=[c[0] for c in CALIBRATIONS])
def test_a_bad_calibration_is_refused_before_the_run_starts(tmp_path, capsys, calibration, label, mutate, name):
    path = tmp_path / "calibration.toml"
    path.write_text(mutate(calibration.read_text()))
    _refused(tmp_path, capsys, ["run", "--calibration", str(path), "--out", str(tmp_path / "r")], [str(path), name])
    assert not (tmp_path / "r").exists()


# --- run directories and checkpoints ----------------------------------------------------------


@pytest.fixture
def run_dir(tmp_path) -> Path:
    """A run directory an earlier build left in stage (c), with its checkpoint."""
    directory = tmp_path / "run"
    with tarfile.open(OLD_RUN) as tar:
        tar.extractall(directory, filter="data")
    return directory


def _rewrite_meta(path: Path, change: Callable[[dict], None]) -> None:
    with zipfile.ZipFile(path) as z:
        members = {name: z.read(name) for name in z.namelist()}
    meta = np.load(io.BytesIO(members["meta.npy"]), allow_pickle=False)
    document = json.loads(str(meta))
    change(document)
    buffer = io.BytesIO()
    np.save(buffer, np.array(json.dumps(document)), allow_pickle=False)
    members["meta.npy"] = buffer.getvalue()
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)


def _set(key: str, value: object) -> Callable[[dict], None]:
    return lambda document: document.__setitem__(key, value)


CHECKPOINTS: list[tuple[str, Callable[[Path], None], str]] = [
    ("truncated", lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]), "checkpoint.npz"),
    ("empty", lambda p: p.write_bytes(b""), "checkpoint.npz"),
    ("random bytes", lambda p: p.write_bytes(np.random.default_rng(1).bytes(4096)), "checkpoint.npz"),
    ("a pickle", lambda p: np.savez(p.with_suffix(""), meta=np.array([{"x": 1}], dtype=object)),
     "checkpoint.npz"),
    ("gone", lambda p: p.unlink(), "checkpoint"),
    ("another format", lambda p: _rewrite_meta(p, _set("format", "something.else")), "format"),
    ("another version", lambda p: _rewrite_meta(p, _set("version", 99)), "version"),
    ("another config", lambda p: _rewrite_meta(p, _set("config_hash", "0" * 64)), "config_hash"),
    ("state not an object", lambda p: _rewrite_meta(p, _set("state", [])), "meta.state"),
    ("rng state missing", lambda p: _rewrite_meta(p, lambda d: d.pop("rng")), "meta.rng"),
]


@pytest.mark.parametrize(("label", "damage", "name"), CHECKPOINTS, ids=[c[0] for c in CHECKPOINTS])
def test_a_bad_checkpoint_is_refused_and_left_alone(run_dir, capsys, label, damage, name):
    damage(run_dir / "checkpoint.npz")
    for argv in (["run", "--resume", str(run_dir)], ["evaluate", str(run_dir), "--reach-targets", "1"]):
        _refused(run_dir, capsys, argv, [name])


RUN_FILES: list[tuple[str, Callable[[Path], None], list[str], str]] = [
    ("config.toml gone", lambda d: (d / "config.toml").unlink(), ["run", "--resume"], "config.toml"),
    ("config.toml broken", lambda d: (d / "config.toml").write_text("[arm\n"), ["run", "--resume"],
     "malformed TOML"),
    ("config.toml changed key", lambda d: _append(d / "config.toml", "\n[bogus]\nx = 1\n"), ["evaluate"], "bogus"),
    ("retired key changed", lambda d: _replace(d / "config.toml", "gate_px = 60.0", "gate_px = 30.0"),
     ["run", "--resume"], "vision.gate_px"),
    ("metrics binary", lambda d: (d / "metrics.json").write_bytes(b"\x00\xff" * 50), ["plots"], "metrics.json"),
    ("metrics a list", lambda d: (d / "metrics.json").write_text("[1, 2]"), ["plots"], "metrics.json"),
    ("metrics NaN", lambda d: (d / "metrics.json").write_text('{"finished": true, "x": NaN}'), ["plots"],
     "metrics.json"),
    ("metrics finished not a boolean", lambda d: (d / "metrics.json").write_text('{"finished": "yes"}'),
     ["run", "--resume"], "metrics.json"),
]


@pytest.mark.parametrize(("label", "damage", "command", "name"), RUN_FILES, ids=[r[0] for r in RUN_FILES])
def test_a_bad_run_directory_is_refused_and_left_alone(run_dir, capsys, label, damage, command, name):
    damage(run_dir)
    _refused(run_dir, capsys, [*command, str(run_dir)], [name])


def test_a_resume_with_other_options_is_refused(run_dir, capsys):
    _refused(run_dir, capsys, ["run", "--resume", str(run_dir), "--seed", "5"], ["--resume", "differ"])


# --- helpers ----------------------------------------------------------------------------------


def _file(directory: Path, name: str) -> Path:
    path = directory / name
    path.write_text("not a directory")
    return path


def _folder(directory: Path, name: str) -> Path:
    path = directory / name
    path.mkdir()
    return path


def _append(path: Path, text: str) -> None:
    path.write_text(path.read_text() + text)


def _replace(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))


def _hashes(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _refused(root: Path, capsys: pytest.CaptureFixture[str], argv: list[str], names: list[str]) -> None:
    before = _hashes(root)
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip() and " pointing.run: " not in line]
    assert code == 2, err
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("pointing"), line
    assert len(line.split(": ", 1)[1]) <= MESSAGE_CHARS + 40, line  # the prefix names the command
    for name in names:
        assert name in line, f"{name!r} not named in: {line}"
    assert "Traceback" not in err
    assert _hashes(root) == before, "a refused input changed files on disk"
    shutil.rmtree(root / "r", ignore_errors=True)
