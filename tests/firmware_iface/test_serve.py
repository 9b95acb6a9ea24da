"""`pointing emulate dynamixel` serves a chain another process can talk to."""

from __future__ import annotations

import json
import os
import random
import select
import signal
import socket
import subprocess
import sys
import time

import pytest

from firmware_iface.dynamixel.client import DynamixelClient
from firmware_iface.serve import parse_ids, parse_models


def test_id_lists():
    assert parse_ids("1,2,3") == (1, 2, 3)
    assert parse_ids("1-3,7") == (1, 2, 3, 7)
    with pytest.raises(ValueError):
        parse_ids("1,1")


def test_the_emulator_runs_as_its_own_process_behind_a_link(tmp_path):
    link = tmp_path / "chain"
    proc = subprocess.Popen([sys.executable, "-m", "pointing.cli", "emulate", "dynamixel", "--ids", "1-3",
                             "--models", "XM540-W270,xl430-w250,XL330-M288", "--link", str(link)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        banner = proc.stdout.readline()  # printed once the link is made
        assert "dynamixel chain [1, 2, 3] (XM540-W270, XL430-W250, XL330-M288) on /dev/pts/" in banner, \
            proc.stderr.read()
        assert link.is_symlink()
        client = DynamixelClient(str(link))
        try:
            found = client.broadcast_ping()
            assert {i: p.model_number for i, p in found.items()} == {1: 1120, 2: 1060, 3: 1200}
        finally:
            client.close()
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    assert not link.exists()


def test_models_one_per_id_or_one_for_all_by_their_e_manual_names():
    assert parse_models(None, 2) == ("XM430-W350", "XM430-W350")
    assert parse_models("XC430-W150", 3) == ("XC430-W150",) * 3
    with pytest.raises(ValueError, match="3 ids, 2 models"):
        parse_models("XC430-W150,XL330-M288", 3)
    with pytest.raises(ValueError, match="did you mean XL330-M288"):
        parse_models("XL330-M228", 1)


def test_bad_ids_exit_2():
    done = subprocess.run([sys.executable, "-m", "pointing.cli", "emulate", "dynamixel", "--ids", "1,1"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "--ids" in done.stderr


# --- `pointing emulate cia402` on a bus another process shares: python-can's udp_multicast ---


def _udp_multicast_bus_or_skip():
    """(group, port) of a multicast bus two python-can buses of this process can share, or skip."""
    pytest.importorskip("msgpack", reason="python-can's udp_multicast interface needs msgpack")
    import can

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:  # a free port: no other test's traffic
        probe.bind(("", 0))
        port = probe.getsockname()[1]
    group = f"239.{random.randrange(1, 255)}.{random.randrange(1, 255)}.{random.randrange(1, 255)}"
    try:
        a = can.Bus(interface="udp_multicast", channel=group, port=port)
        b = can.Bus(interface="udp_multicast", channel=group, port=port)
    except (can.CanError, OSError) as exc:
        pytest.skip(f"no udp_multicast bus here: {exc}")
    try:
        a.send(can.Message(arbitration_id=0x123, data=b"ping", is_extended_id=False))
        got = b.recv(2.0)
    finally:
        a.shutdown()
        b.shutdown()
    if got is None or got.arbitration_id != 0x123:
        pytest.skip(f"multicast to {group} is not delivered on this machine (no multicast route on lo?)")
    return group, port


def _first_line(proc: subprocess.Popen, timeout_s: float) -> str:
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    return proc.stdout.readline() if ready else ""


def test_cia402_drives_served_by_another_process_over_udp_multicast():
    from firmware_iface.cia402 import JointSpec, State
    from tests.firmware_iface.cia402_helpers import SCALING, FastClient

    group, port = _udp_multicast_bus_or_skip()
    # The port is not a flag of `pointing emulate`; python-can takes extra bus arguments from
    # CAN_CONFIG, as from its config file.
    env = {**os.environ, "CAN_CONFIG": json.dumps({"port": port})}
    proc = subprocess.Popen([sys.executable, "-m", "pointing.cli", "emulate", "cia402", "--interface",
                             "udp_multicast", "--channel", group, "--nodes", "1-2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        banner = _first_line(proc, 30.0)
        assert f"CiA 402 drives [1, 2] on udp_multicast:{group}" in banner, proc.stderr.read()
        joints = (JointSpec("j1", 1, SCALING, (-1.0, 1.0)), JointSpec("j2", 2, SCALING, (-1.0, 1.0)))
        client = FastClient(joints, interface="udp_multicast", channel=group, port=port)
        try:
            client.start()  # NMT start-up, PDO mapping, profile position, OPERATION ENABLED
            assert client.state("j1") == State.OPERATION_ENABLED == client.state("j2")
            assert all(client.uses_pdo.values())
            reached = client.move_to("j1", 0.2, timeout=10.0)
            assert abs(reached - 0.2) < 1e-3
            assert abs(client.read()["j2"]) < 1e-3  # the other drive held where it stood
        finally:
            client.close()
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0


def test_a_link_to_something_that_exists_is_refused_and_left_as_it_was(tmp_path):
    elsewhere = tmp_path / "adapter"
    elsewhere.write_text("")
    link = tmp_path / "chain"
    link.symlink_to(elsewhere)
    done = subprocess.run([sys.executable, "-m", "pointing.cli", "emulate", "dynamixel", "--link", str(link)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stderr
    assert f"pointing: error: {link}: exists (a link to {elsewhere})" in done.stderr
    assert link.is_symlink() and os.readlink(link) == str(elsewhere)


def test_a_stale_link_an_earlier_emulator_left_is_replaced(tmp_path):
    link = tmp_path / "chain"
    link.symlink_to(tmp_path / "gone-pts")
    proc = subprocess.Popen([sys.executable, "-m", "pointing.cli", "emulate", "dynamixel", "--link", str(link)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert "on /dev/pts/" in proc.stdout.readline(), proc.stderr.read()
        assert os.readlink(link).startswith("/dev/pts/")
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    assert not link.is_symlink()


def test_the_feetech_emulator_runs_as_its_own_process_for_the_vendors_sdk(tmp_path, monkeypatch):
    sdk = pytest.importorskip("scservo_sdk", reason="ftservo-python-sdk is not installed (pip install '.[test]')")
    # A generous reply window: the SDK's 50 ms is sized for a servo, not for a loaded machine.
    monkeypatch.setattr(sdk.port_handler, "LATENCY_TIMER", 250)
    link = tmp_path / "sts"
    proc = subprocess.Popen([sys.executable, "-m", "pointing.cli", "emulate", "feetech", "--ids", "1-3",
                             "--link", str(link)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        banner = proc.stdout.readline()  # printed once the link is made
        assert "feetech STS3215 chain [1, 2, 3] on /dev/pts/" in banner, proc.stderr.read()
        handler = sdk.PortHandler(str(link))
        assert handler.openPort()
        try:
            servos = sdk.sms_sts(handler)
            assert [servos.ping(i) for i in (1, 2, 3)] == [(777, sdk.COMM_SUCCESS, 0)] * 3
        finally:
            handler.closePort()
    finally:
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    assert not link.exists()
