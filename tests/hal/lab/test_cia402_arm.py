"""Cia402Arm against emulated CiA 402 drives on a python-can virtual bus: limits, faults."""

from __future__ import annotations

import itertools
import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_iface.cia402 import Cia402Emulator, JointScaling, State
from firmware_iface.cia402.statemachine import SW_SETPOINT_ACK
from hal import registry
from hal.clock import ManualClock
from hal.config_schema import ConfigError, validate
from hal.errors import DeviceFault, NotEnabledError, UnsafeCommandError
from hal.lab.can_robot import Options, open_arm, open_robot
from hal.lab.cia402_arm import Cia402Arm
from hal.registry import RobotSpec
from hal.safety import SafeArm
from hal.spec import CameraSpec
from tests.hal.conftest import SAFETY, SPEC
from tests.timing import BACKSTOP_S, scaled, wait_until

IDS = (1, 2, 3, 4, 5, 6)
# J2 mounted the other way round, with an offset: both directions of the mapping are used.
SCALINGS = (JointScaling(), JointScaling(direction=-1, zero_offset_counts=250_000),
            *(JointScaling() for _ in range(4)))
_channels = itertools.count()


def _start_counts():
    start = (math.radians(70), math.radians(120), 0.0, 0.0, 0.0, 0.0)
    return {n: s.to_counts(q) for n, s, q in zip(IDS, SCALINGS, start)}


# The real-time supervision a loaded machine can keep: a second of host or drive silence (a
# quarter of a second, the default, is a heartbeat thread held back once too often at load 12).
TOLERANT = {"HEARTBEAT_TIMEOUT": scaled(1.0), "CONSUMER_TIMEOUT_MS": round(scaled(1000))}


@pytest.fixture
def drives():
    channel = f"test-cia402-arm-{next(_channels)}"
    emulator = Cia402Emulator(IDS, channel=channel, initial_positions=_start_counts()).start()
    arm = Cia402Arm(SPEC, interface="virtual", channel=channel, node_ids=IDS, scalings=SCALINGS, timeouts=TOLERANT)
    safe = SafeArm(arm, SAFETY)
    yield emulator, arm, safe, channel
    safe.close()
    emulator.stop()


@pytest.fixture
def active(drives):
    emulator, arm, safe, channel = drives
    safe.configure()
    safe.activate()
    return drives


def _wait_fault(safe) -> DeviceFault:
    """The DeviceFault the arm's reads raise once the drives' fault reaches it."""
    faults: list[DeviceFault] = []

    def faulted() -> bool:
        try:
            safe.read()
        except DeviceFault as fault:
            faults.append(fault)
            return True
        return False

    assert wait_until(faulted, poll_s=0.01), "no DeviceFault"
    return faults[0]


def _stopped(emulator, but: int) -> None:
    for nid in IDS:
        if nid != but and not emulator[nid].faults.bus_off:
            assert emulator[nid].state in (State.QUICK_STOP_ACTIVE, State.FAULT), (nid, emulator[nid].state)


def test_calibrated_limits_land_in_0x607d(drives):
    emulator, arm, safe, _ = drives
    safe.configure()
    for k, (nid, lim) in enumerate(zip(IDS, SPEC.limits)):
        expected = sorted(SCALINGS[k].to_counts(q) for q in (lim.lower, lim.upper))
        assert emulator[nid].limits == tuple(expected)
    for k, nid in enumerate(IDS[2:], start=2):
        margin = SCALINGS[k].to_counts(math.radians(2.0))
        assert emulator[nid].limits == (-margin, margin)
    # configured, not enabled: the power stages stay off until activation
    assert all(emulator[n].state == State.SWITCH_ON_DISABLED for n in IDS)


def test_activation_enables_in_profile_position_without_a_jump(drives):
    emulator, arm, safe, _ = drives
    safe.configure()
    before = safe.read().positions
    safe.activate()
    assert all(emulator[n].state == State.OPERATION_ENABLED and emulator[n].mode == 1 for n in IDS)
    for _ in range(20):  # the drives' next positions, each read polling the bus: none has jumped
        assert np.allclose(safe.read().positions, before, atol=math.radians(0.05))
    result = safe.move_to(np.radians([50.0, 150.0]))
    assert np.allclose(result.state.positions, np.radians([50.0, 150.0]), atol=SAFETY.arrival_tolerance)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.floats(-10, 10, allow_nan=False), st.floats(-10, 10, allow_nan=False)),
                min_size=1, max_size=6))
def test_nothing_outside_the_calibrated_limits_reaches_the_drives(active, commands):
    emulator, arm, safe, _ = active
    for command in commands:
        safe.command(np.array(command))
    for nid in IDS:
        low, high = arm.limits_counts[nid]
        received = emulator[nid].received_targets
        assert all(low <= t <= high for t in received), (nid, low, high, received)
        assert emulator[nid].clamped_targets == []


def _names_node_and_bus(fault: DeviceFault, nid: int, channel: str) -> None:
    assert f"node {nid}" in fault.message and channel in fault.message, fault.message


def test_emcy_becomes_a_device_fault_and_the_arm_stops(active):
    emulator, arm, safe, channel = active
    emulator[2].inject_fault("overload")
    fault = _wait_fault(safe)
    _names_node_and_bus(fault, 2, channel)
    assert "EMCY 0x2310" in fault.message
    _stopped(emulator, but=2)
    with pytest.raises(DeviceFault, match="reactivate first"):
        safe.command(np.radians([70.0, 120.0]))
    safe.deactivate()
    safe.activate()  # a fault reset brings it back
    assert emulator[2].state == State.OPERATION_ENABLED


def test_lost_heartbeat_becomes_a_device_fault(active):
    emulator, arm, safe, channel = active
    with emulator.lock:
        emulator[4].node.set_data(0x1017, 0, (0).to_bytes(2, "little"), check_writable=False)
    fault = _wait_fault(safe)
    _names_node_and_bus(fault, 4, channel)
    assert "heartbeat" in fault.message
    _stopped(emulator, but=4)


def test_host_heartbeat_lost_faults_the_drives(active):
    emulator, arm, safe, channel = active
    # CiA 301: a consumer monitors only after its producer's first heartbeat; a loaded machine
    # may get here before the host's first one arrived, and then nothing is lost to notice.
    assert wait_until(lambda: all(emulator[n].monitoring_host for n in IDS)), \
        "the drives never heard the host's heartbeat"
    arm.client.stop_host_heartbeat()
    fault = _wait_fault(safe)
    assert "EMCY 0x8130" in fault.message and channel in fault.message, fault.message


def test_bus_off_becomes_a_device_fault(active):
    emulator, arm, safe, channel = active
    emulator[1].faults.bus_off = True
    fault = _wait_fault(safe)
    _names_node_and_bus(fault, 1, channel)
    _stopped(emulator, but=1)


def test_stuck_joint_becomes_a_device_fault(active):
    emulator, arm, safe, channel = active
    emulator[1].faults.stuck = True
    with pytest.raises(DeviceFault) as caught:
        safe.move_to(np.radians([100.0, 120.0]))
    _names_node_and_bus(caught.value, 1, channel)
    assert "0x8611" in caught.value.message
    _stopped(emulator, but=1)


def test_options_and_registry_entry(tmp_path):
    section = {"interface": "virtual", "channel": "x", "bitrate": 500000}
    options = validate(Options, section, "test", prefix="can")
    assert options.node_ids == IDS and len(options.scalings()) == 6
    with pytest.raises(ConfigError):
        validate(Options, {"node_ids": [1, 1, 2, 3, 4, 5]}, "test", prefix="can")
    with pytest.raises(ConfigError):
        validate(Options, {"direction": [1, 0, 1, 1, 1, 1]}, "test", prefix="can")
    spec = RobotSpec(arm=SPEC, safety=SAFETY, camera=CameraSpec(), pointing=None,  # type: ignore[arg-type]
                     rest_pose=(1.2, 2.0))
    with pytest.raises(ConfigError, match=r"can\.camera\.file\.path: Field required"):
        validate(Options, {**section, "camera": {"kind": "file"}}, "test", prefix="can")
    with_camera = validate(Options, {**section, "camera": {"kind": "file", "path": str(_recording(tmp_path))}},
                           "test", prefix="can")
    robot = registry.open_robot("can", spec, with_camera)  # as `--backend can` opens it
    try:
        assert robot.name == "can" and type(robot.camera).__name__ == "FileCamera"
        assert type(robot.demonstrator).__name__ == "KeyboardDemonstrator"
        robot.camera.configure()
        assert robot.camera.read().image.shape == (480, 640, 3)
    finally:
        robot.close()


def _recording(directory):
    import cv2

    path = directory / "table.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
    for _ in range(3):
        writer.write(np.full((480, 640, 3), 255, np.uint8))
    writer.release()
    return path


def test_open_arm_runs_the_real_arm_with_a_wall_clock_watchdog():
    spec = RobotSpec(arm=SPEC, safety=SAFETY, camera=CameraSpec(), pointing=None,  # type: ignore[arg-type]
                     rest_pose=(1.2, 2.0))
    channel = f"test-cia402-open-arm-{next(_channels)}"
    start = {1: JointScaling().to_counts(math.radians(70)), 2: JointScaling().to_counts(math.radians(120))}
    with Cia402Emulator(IDS, channel=channel, initial_positions=start) as emulator:
        arm = open_arm(spec, Options(interface="virtual", channel=channel))
        assert isinstance(arm.arm, Cia402Arm) and arm._thread is not None and arm._thread.is_alive()
        arm.configure()
        arm.activate()
        here = arm.read().positions
        arm.move_to(here + math.radians(2.0), timeout=2.0)
        arm.close()
        assert all(emulator[n].state == State.SWITCH_ON_DISABLED for n in IDS)


def test_identity_names_bus_nodes_and_each_drives_identity_object(drives):
    emulator, arm, safe, channel = drives
    before = arm.identity()  # read over a connection opened for it
    assert {k: before[k] for k in ("arm", "arm.interface", "arm.channel", "arm.node_ids")} == {
        "arm": "cia402", "arm.interface": "virtual", "arm.channel": channel, "arm.node_ids": "1,2,3,4,5,6"}
    assert before["arm.node2"] == "vendor=0x00000000 product=0x00000402 revision=0x00010000 serial=0x00000002"
    safe.configure()
    assert safe.identity() == before
    emulator[2].serial_number = 0xBEEF  # another drive on node 2
    other = Cia402Arm(SPEC, interface="virtual", channel=channel, node_ids=IDS, scalings=SCALINGS,
                      timeouts=TOLERANT)
    changed = other.identity()
    assert {k for k in before if changed[k] != before[k]} == {"arm.node2"}
    assert changed["arm.node2"].endswith("serial=0x0000BEEF")


def test_can_emu_identity_is_stable_across_runs():
    from tests.pointing.run_helpers import open_backend_named

    seen = []
    for _ in range(2):
        with open_backend_named("can-emu") as robot:
            robot.arm.configure()
            seen.append(robot.identity())
    assert seen[0] == seen[1] and seen[0]["arm.channel"] == "emulated" and seen[0]["backend"] == "can-emu"
    assert len({seen[0][f"arm.node{n}"] for n in IDS}) == 6  # six drives, six serial numbers


def settled(arm) -> None:
    """Until activation's handshakes are over and the drives' answer to their end is in: a
    write then starts from a drive that shows no acknowledge (see the client's module doc)."""
    assert wait_for_drive(lambda: not arm.client.setpoint_handshakes and not any(
        node.tpdo_values[0x6041] & SW_SETPOINT_ACK for node in arm.client.nodes.values()), arm)


def test_a_write_does_not_wait_for_the_acknowledge_and_a_silent_drive_is_named(active):
    emulator, arm, safe, channel = active
    settled(arm)
    with emulator.lock:
        emulator[2].mode = 0  # out of profile position mode: it will never acknowledge
    clock = ManualClock()
    arm.client.setpoints.clock = clock.now  # the handshake's age, on a clock the test moves
    # Below the safety layer: the write itself. It returns with the drive never acknowledging,
    # so it did not wait for an acknowledge (waiting would have ended in a timeout here).
    arm.command(np.radians([70.0, 121.0]))
    assert "j2" in arm.client.setpoint_handshakes  # in flight
    arm.poll()
    assert "j2" in arm.client.setpoint_handshakes and arm.fault is None  # not timed out yet
    clock.advance(arm.client.SETPOINT_ACK_TIMEOUT * 1.2)
    with pytest.raises(DeviceFault, match="acknowledge") as caught:
        safe.read()
    _names_node_and_bus(caught.value, 2, channel)
    _stopped(emulator, but=0)


def test_a_newer_set_point_waits_for_the_acknowledge_and_only_the_latest_goes_out(active):
    emulator, arm, _, _ = active
    settled(arm)
    with emulator.lock:  # the drives hear nothing until the host has written all three
        arm.command(np.radians([72.0, 120.0]))
        arm.command(np.radians([73.0, 120.0]))
        arm.command(np.radians([74.0, 120.0]))
        assert arm.client.setpoint_handshakes["j1"].queued == SCALINGS[0].to_counts(math.radians(74.0))
    assert wait_for_drive(lambda: emulator[1].target == SCALINGS[0].to_counts(math.radians(74.0)), arm)
    sent = set(emulator[1].received_targets)
    assert SCALINGS[0].to_counts(math.radians(73.0)) not in sent


def wait_for_drive(predicate, arm) -> bool:
    """Until the drive shows `predicate`, the arm polling its handshakes meanwhile."""
    def polled() -> bool:
        arm.poll()
        return predicate()
    return wait_until(polled)


def test_a_write_after_a_stop_is_refused_and_never_re_enables_the_drives(active):
    emulator, arm, safe, _ = active
    here = safe.read().positions
    arm.estop()  # the backend's quick stop, with no latch above it
    assert all(emulator[n].state == State.QUICK_STOP_ACTIVE for n in IDS)
    with pytest.raises(NotEnabledError, match="enable"):
        arm.command(here)
    assert all(emulator[n].state == State.QUICK_STOP_ACTIVE for n in IDS)
    arm.enable()
    assert all(emulator[n].state == State.OPERATION_ENABLED for n in IDS)
    arm.command(here)


def test_below_the_safety_layer_a_target_outside_the_limits_is_refused(active):
    emulator, arm, _, _ = active
    before = {n: list(emulator[n].received_targets) for n in IDS}
    sent = dict(arm._sent)
    lim1, lim2 = SPEC.limits
    for target in ([lim1.upper + math.radians(0.01), lim2.lower + 0.1],
                   [lim1.lower + 0.1, lim2.lower - math.radians(1.0)]):
        with pytest.raises(UnsafeCommandError, match="outside its limits"):
            arm.command(np.array(target))
    # Nothing was sent: no drive received a target it had not received before, or the one the
    # fixture's last command set (on a loaded machine its frames may be handled only now).
    assert arm._sent == sent
    for n in IDS:
        allowed = set(before[n]) | ({sent[n]} if n in sent else set())
        assert set(emulator[n].received_targets) <= allowed, (n, before[n], list(emulator[n].received_targets))
    assert arm.fault is None  # a refusal is not a device fault


def test_a_target_clipped_to_a_limit_is_not_refused_after_the_unit_conversion(active):
    _, arm, _, _ = active
    # J2 is mounted reversed with an offset: its upper limit is its lowest count.
    for target in ([lim.upper for lim in SPEC.limits], [lim.lower for lim in SPEC.limits]):
        arm.command(np.array(target))
        for k, nid in enumerate(IDS[:2]):
            assert arm._sent[nid] == SCALINGS[k].to_counts(target[k])
            assert arm._sent[nid] in arm.limits_counts[nid]
