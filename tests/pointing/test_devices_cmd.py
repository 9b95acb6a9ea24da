"""`pointing devices`: the listing (on this machine and on a kernel tree built in a folder),
the probe of an arm on both emulated backends and on the serial backend against an emulated
chain, and the serial port that has no default."""

from __future__ import annotations

import json
import tomllib

import pytest

from firmware_iface.dynamixel import DynamixelChainEmulator
from firmware_iface.feetech import FeetechChainEmulator
from hal.arm import Arm
from hal.config_schema import ConfigError
from hal.lab import discovery
from hal.lab.serial_robot import Options, open_arm
from hal.safety import SafeArm
from pointing.cli import devices_cmd
from pointing.cli.main import main
from pointing.setup.config import load, robot_spec
from pointing.setup.defaults import render_defaults
from tests.hal.lab.test_discovery import FTDI_BY_ID, _comports, _ftdi_tree

serial_ports = discovery.serial_ports  # the real one, before a test replaces it


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["devices", *argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def never_powered(monkeypatch):
    """Fails the test if anything switches torque or a power stage on."""
    def refuse(self, *args, **kwargs):
        raise AssertionError("pointing devices must not activate or enable the arm")

    for cls in (SafeArm, Arm):
        monkeypatch.setattr(cls, "activate", refuse)
        monkeypatch.setattr(cls, "enable", refuse)


# --- the listing -----------------------------------------------------------------------


def test_the_listing_on_this_machine_succeeds_whatever_it_finds(capsys):
    code, out, err = _run(capsys)
    assert code == 0, err
    assert "serial ports:" in out and "cameras:" in out and "CAN interfaces" in out
    if not discovery.serial_ports():
        assert "no serial ports found" in out
    code, out, _ = _run(capsys, "--json")
    report = json.loads(out)
    assert code == 0 and set(report) >= {"serial_ports", "cameras", "can_interfaces", "warnings"}


def test_no_serial_ports_is_said_so(capsys, monkeypatch):
    monkeypatch.setattr(discovery, "serial_ports", lambda: serial_ports(comports=list))
    code, out, _ = _run(capsys)
    assert code == 0 and "  no serial ports found" in out.splitlines()


def _fake_ftdi(monkeypatch, tmp_path, latency: str) -> None:
    roots = _ftdi_tree(tmp_path, latency=latency)
    monkeypatch.setattr(discovery, "serial_ports", lambda: serial_ports(roots, comports=_comports("/dev/ttyUSB0")))


def test_an_ftdi_latency_timer_of_16_ms_is_warned_about_with_the_fix(capsys, monkeypatch, tmp_path):
    _fake_ftdi(monkeypatch, tmp_path, "16\n")
    code, out, _ = _run(capsys)
    assert code == 0
    assert FTDI_BY_ID in out and "latency timer 16 ms" in out
    [warning] = [line for line in out.splitlines() if line.startswith("warning:")]
    assert "echo 1 | sudo tee /sys/bus/usb-serial/devices/ttyUSB0/latency_timer" in warning
    assert devices_cmd.UDEV_RULE in warning and "/etc/udev/rules.d/99-ftdi-latency.rules" in warning
    assert "10 ms" in warning and "16 ms" in warning  # why: longer than the control period
    _, out, _ = _run(capsys, "--json")
    report = json.loads(out)
    assert report["serial_ports"][0]["latency_timer_ms"] == 16 and len(report["warnings"]) == 1
    assert report["serial_ports"][0]["by_id"] == [str(tmp_path / "dev" / "serial" / "by-id" / FTDI_BY_ID)]


def test_a_latency_timer_of_1_ms_is_fine(capsys, monkeypatch, tmp_path):
    _fake_ftdi(monkeypatch, tmp_path, "1\n")
    _, out, _ = _run(capsys, "--json")
    assert json.loads(out)["warnings"] == []
    assert devices_cmd.latency_warning("/dev/ttyUSB0", 2, 0.01) is None
    assert devices_cmd.latency_warning("/dev/ttyUSB0", 3, 0.01) is not None


# --- probing an arm --------------------------------------------------------------------


@pytest.mark.parametrize("name", ["serial-emu", "can-emu", "feetech-emu"])
def test_probe_an_emulated_arm_with_torque_off(capsys, never_powered, name):
    code, out, err = _run(capsys, "--backend", name, "--json")
    assert code == 0, err
    report = json.loads(out)
    assert report["backend"] == name
    assert report["identity"]["arm.node_ids" if name == "can-emu" else "arm.ids"] == "1,2,3,4,5,6"
    assert set(report["joints_deg"]) == {"j1", "j2", "j3", "j4", "j5", "j6"}
    assert report["joints_deg"]["j1"] == pytest.approx(105.0, abs=0.5)  # the sim starts at rest
    assert isinstance(report["negotiated"], dict)
    code, out, _ = _run(capsys, "--backend", name)
    assert code == 0 and "torque and power off" in out and "joints: j1 " in out and "negotiated" in out


def test_probe_the_serial_backend_and_warn_about_its_port_latency(capsys, never_powered, monkeypatch, tmp_path):
    seen = []

    def latency(port, roots=None):
        seen.append(port)
        return 16

    monkeypatch.setattr(discovery, "latency_timer_ms", latency)
    with DynamixelChainEmulator() as chain:  # started, and stopped at the end
        config = tmp_path / "lab.toml"
        config.write_text(f'[serial]\nport = "{chain.port}"\n')
        code, out, err = _run(capsys, "--backend", "serial", "--config", str(config), "--json")
        torque = [chain.servo(i).get("torque_enable") for i in range(1, 7)]
    assert code == 0, err
    report = json.loads(out)
    assert report["identity"]["arm.port"] == chain.port and seen == [chain.port]
    assert torque == [0] * 6
    [warning] = report["warnings"]
    assert warning.startswith(f"{chain.port}: FTDI latency timer 16 ms")


def test_probe_the_feetech_backend_on_an_emulated_sts3215_chain(capsys, never_powered, monkeypatch, tmp_path):
    monkeypatch.setattr(discovery, "latency_timer_ms", lambda port, roots=None: None)
    with FeetechChainEmulator() as chain:
        config = tmp_path / "lab.toml"
        config.write_text(f'[feetech]\nport = "{chain.port}"\n')
        code, out, err = _run(capsys, "--backend", "feetech", "--config", str(config), "--json")
        torque = [chain.servo(i).get("torque_enable") for i in range(1, 7)]
        limits = [(chain.servo(i).get("min_angle_limit"), chain.servo(i).get("max_angle_limit")) for i in (1, 2)]
    assert code == 0, err
    report = json.loads(out)
    assert report["identity"]["arm"] == "feetech STS3215"
    assert report["identity"]["arm.models"] == ",".join(["777"] * 6)
    assert report["negotiated"] == {"read": "sync read (the protocol has no fast sync read)"}
    assert torque == [0] * 6 and limits == [(1366, 2275), (1366, 2731)]  # the firmware limits, written


def test_a_port_that_does_not_exist_is_one_line_naming_it(capsys, tmp_path):
    missing = "/dev/serial/by-id/usb-FTDI_nothing_here-if00-port0"
    config = tmp_path / "lab.toml"
    config.write_text(f'[serial]\nport = "{missing}"\n')
    code, out, err = _run(capsys, "--backend", "serial", "--config", str(config))
    assert code == 1 and out == ""
    [line] = err.strip().splitlines()
    assert line.startswith("pointing: device error:") and missing in line


# --- the serial port has no default ----------------------------------------------------


def test_the_serial_backend_refuses_a_config_without_a_port(capsys):
    code, out, err = _run(capsys, "--backend", "serial")
    assert code == 2 and out == ""
    [line] = err.strip().splitlines()
    assert "serial.port: not set" in line and "pointing devices" in line and "/dev/serial/by-id/" in line
    with pytest.raises(ConfigError, match=r"serial: port"):  # and again where the arm is opened
        open_arm(robot_spec(load(None)), Options())


def test_the_defaults_have_no_port_and_say_why(tmp_path):
    text = render_defaults()
    lines = [line for line in text.splitlines() if "port =" in line and "dynamixel" not in line]
    assert len(lines) == 2  # [serial] and [feetech]
    for line in lines:
        assert line.startswith("# port = ") and "pointing devices" in line and "by-id" in line
    assert "ttyUSB0" not in text
    assert "port" not in tomllib.loads(text)["serial"] and "port" not in tomllib.loads(text)["feetech"]
    path = tmp_path / "pointing.toml"
    path.write_text(text)
    for name in ("sim", "serial-emu", "can-emu", "can", "feetech-emu"):  # only the lab's chains need the port
        assert load(path, {"backend": name}).backend == name
    for name in ("serial", "feetech"):
        with pytest.raises(ConfigError) as refused:  # refused where it is read, before anything is opened
            load(path, {"backend": name})
        assert refused.value.source == str(path) and refused.value.key == f"{name}.port"
