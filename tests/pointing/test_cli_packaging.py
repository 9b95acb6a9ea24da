"""What a user of the installed command meets: `--version`, the shipped layouts and example
configs, "did you mean" for a mistyped flag, command or key, pure JSON on stdout for every
`--json`, and the libraries' warnings kept off the terminal unless `--debug`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

from pointing import assets
from tests.pointing.run_helpers import pointing

ASSETS = Path(__file__).resolve().parents[2] / "pointing" / "assets"


def test_version_is_the_installed_packages() -> None:
    done = pointing("--version")
    assert done.returncode == 0 and done.stdout.strip() == f"pointing {version('pointing-stack')}"


@pytest.mark.parametrize(("flags", "name"), [([], "foxglove-layout.json"),
                                             (["--studio-1.48"], "foxglove-layout-studio-1.48.json")])
def test_layout_writes_the_shipped_layout(tmp_path: Path, flags: list[str], name: str) -> None:
    out = tmp_path / "layout.json"
    done = pointing("layout", *flags, "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert out.read_text() == (ASSETS / name).read_text() and json.loads(out.read_text())["layout"]
    assert done.stdout == ""


def test_an_example_config_prints_and_loads(tmp_path: Path) -> None:
    from pointing.setup.config import load

    done = pointing("config", "--example", "other-arm")
    assert done.returncode == 0 and done.stdout == assets.example_config("other-arm")
    path = tmp_path / "arm.toml"
    path.write_text(done.stdout)
    assert list(load(path).arm.link_lengths_m) == [0.16, 0.22]


@pytest.mark.parametrize(("args", "says"), [
    (["run", "--episods", "3"], "did you mean --episodes?"),
    (["rn"], "did you mean run?"),
    (["evaluate", "x", "--reach-targtes", "3"], "did you mean --reach-targets?"),
])
def test_a_mistyped_flag_or_command_is_one_line_with_the_closest(args: list[str], says: str) -> None:
    done = pointing(*args)
    assert done.returncode == 2 and says in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_a_mistyped_key_names_the_closest(tmp_path: Path) -> None:
    path = tmp_path / "typo.toml"
    path.write_text("[learner]\nepisods = 3\n")
    done = pointing("config", "--check", str(path))
    assert done.returncode == 2
    assert "learner.episods: unknown key; did you mean 'episodes'?" in done.stderr


def test_look_and_devices_json_is_one_object_on_stdout_and_nothing_else(tmp_path: Path) -> None:
    """(`evaluate --json` and `replay --json` are checked on the example's run, tests/examples.)"""
    look = ["look", "--json", "--pose", "200", "150", "--out", str(tmp_path / "look")]  # clipped: it says so
    for args in (look, ["devices", "--json"]):
        done = pointing(*args)
        assert done.returncode == 0, (args, done.stderr)
        assert isinstance(json.loads(done.stdout), dict), args  # the whole of stdout parses
        if args is look:
            assert "pose clipped" in done.stderr


def test_opencvs_warnings_stay_off_the_terminal_unless_debug(tmp_path: Path) -> None:
    """A missing camera on the lab's backend (its arm an emulated chain on a pseudo-terminal):
    one line naming the camera; OpenCV's own lines about the backends it tried only with --debug."""
    link = tmp_path / "port"
    emulator = subprocess.Popen([sys.executable, "-m", "pointing.cli", "emulate", "dynamixel", "--link", str(link)],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert emulator.stdout is not None and "linked at" in emulator.stdout.readline()  # it serves
        config = tmp_path / "lab.toml"
        config.write_text(f'[serial]\nport = "{link}"\n[serial.camera]\nkind = "usb"\ndevice = "/dev/video63"\n'
                          "[learner]\ninput_box_px = [10, 10, 600, 400]\neye_px = [100, 100]\n")
        env = {k: v for k, v in os.environ.items() if k != "OPENCV_LOG_LEVEL"}  # as a user's shell has it
        quiet, loud = (subprocess.run([sys.executable, "-m", "pointing.cli", *debug, "look", "--backend", "serial",
                                       "--config", str(config), "--out", str(tmp_path / "l")],
                                      capture_output=True, text=True, timeout=120, env=env)
                       for debug in ([], ["--debug"]))
    finally:
        emulator.terminate()
        emulator.wait(timeout=30)
    assert quiet.returncode == 1 and quiet.stderr.strip().splitlines() == [
        "pointing: device error: usb:/dev/video63: cannot open /dev/video63 (unplugged, busy or not a V4L2 camera?)"]
    assert "WARN" in loud.stderr and loud.stderr.strip().splitlines()[-1] == quiet.stderr.strip()
