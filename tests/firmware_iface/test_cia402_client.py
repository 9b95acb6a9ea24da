"""The host client against six emulated drives on one virtual bus, in wall time."""

from __future__ import annotations

import math
import random

import can
import pytest

from firmware_iface.cia402 import (
    Cia402Client,
    Cia402CommandError,
    Cia402ConfigError,
    Cia402EmcyError,
    Cia402FaultError,
    Cia402HeartbeatError,
    Cia402SdoTimeoutError,
    JointScaling,
    JointSpec,
    State,
    default_joints,
)

from .cia402_helpers import JOINTS, START_RAD, channel, emulated_arm, wait_for


def drain(client, kind=Cia402EmcyError, timeout=1.0):
    """The errors of ``kind`` that check() raises within ``timeout`` (at most one per node and
    message, since a lost heartbeat is raised again on every call while it lasts)."""
    seen: dict[tuple[int, str], Exception] = {}

    def collect() -> bool:
        for _ in range(20):
            try:
                client.check()
                break
            except kind as exc:
                seen.setdefault((exc.node_id, exc.what), exc)
        return bool(seen)
    wait_for(collect, timeout)
    collect()
    return list(seen.values())


def test_six_drives_come_up_operation_enabled_with_pdos():
    with emulated_arm() as (emulator, client):
        assert all(client.uses_pdo.values())
        assert {client.state(j.name) for j in JOINTS} == {State.OPERATION_ENABLED}
        positions = client.read()
        for j in JOINTS:
            assert positions[j.name] == pytest.approx(START_RAD[j.node_id], abs=1e-3)
        assert all(emulator[n].mode == 1 for n in range(1, 7))  # profile position


def test_profile_position_move_in_radians():
    with emulated_arm() as (emulator, client):
        reached = client.move_to("j1", math.radians(75), timeout=2.0)
        assert reached == pytest.approx(math.radians(75), abs=1e-4)
        client.command("j2", math.radians(130))
        client.wait_reached(["j2"], timeout=2.0)
        assert client.read()["j2"] == pytest.approx(math.radians(130), abs=1e-4)
        # The held joints stayed put.
        assert emulator[3].position_actual == emulator[3].motion.position


def test_held_joints_refuse_commands_and_limits_refuse_before_the_wire():
    with emulated_arm() as (emulator, client):
        with pytest.raises(Cia402CommandError, match="held"):
            client.command("j3", 0.0)
        rng = random.Random(4)
        for _ in range(12):
            target = math.radians(rng.uniform(0, 200))
            try:
                client.command("j1", target)
            except Cia402CommandError as exc:
                assert exc.node_id == 1
        with pytest.raises(Cia402CommandError):
            client.command("j2", float("nan"))
        for joint in JOINTS:
            low, high = joint.limits_counts
            received = emulator[joint.node_id].received_targets
            assert all(low <= t <= high for t in received), joint.name
            assert emulator[joint.node_id].clamped_targets == []


def test_quick_stop_then_enable_again():
    with emulated_arm() as (emulator, client):
        client.command("j1", math.radians(110))
        wait_for(lambda: abs(emulator[1].motion.velocity) > 100, 1.0)
        client.quick_stop()
        assert client.state("j1") == State.QUICK_STOP_ACTIVE
        assert wait_for(lambda: emulator[1].motion.standing, 1.0)
        stopped_at = client.read()["j1"]
        assert stopped_at < math.radians(109)
        client.enable(["j1"])
        assert client.state("j1") == State.OPERATION_ENABLED
        assert client.read()["j1"] == pytest.approx(stopped_at, abs=1e-3)  # no jump


def test_emcy_becomes_a_typed_error_and_fault_reset_recovers():
    with emulated_arm() as (emulator, client):
        emulator[2].inject_fault("overload")
        errors = drain(client)
        assert [(e.node_id, e.code) for e in errors] == [(2, 0x2310)]
        assert "node 2" in str(errors[0])
        assert wait_for(lambda: client.state("j2") == State.FAULT)
        client.fault_reset(["j2"])
        assert client.state("j2") == State.SWITCH_ON_DISABLED
        client.enable(["j2"])
        assert client.move_to("j2", math.radians(100)) == pytest.approx(math.radians(100), abs=1e-4)


def test_silent_host_faults_every_drive_and_client_reports_each():
    with emulated_arm() as (emulator, client):
        assert wait_for(lambda: all(emulator[n].monitoring_host for n in range(1, 7)))
        client.stop_host_heartbeat()
        assert wait_for(lambda: all(emulator[n].state == State.FAULT for n in range(1, 7)))
        errors: list = []

        def all_reported() -> bool:
            errors.extend(drain(client, timeout=0.0))
            return {e.node_id for e in errors} == set(range(1, 7))
        assert wait_for(all_reported, 1.0)
        assert {e.code for e in errors} == {0x8130}
        client.start_host_heartbeat()
        client.enable()  # from FAULT via fault reset
        assert {client.state(j.name) for j in JOINTS} == {State.OPERATION_ENABLED}


def test_drive_going_bus_off_is_reported_as_lost_heartbeat():
    with emulated_arm() as (emulator, client):
        emulator[4].faults.bus_off = True
        errors = drain(client, Cia402HeartbeatError, timeout=1.0)
        assert errors and errors[0].node_id == 4 and "no heartbeat" in errors[0].what


def test_stuck_joint_ends_in_a_fault_naming_the_node():
    with emulated_arm(setup=lambda e: setattr(e[1].faults, "stuck", True)) as (emulator, client):
        with pytest.raises(Cia402FaultError) as info:
            client.move_to("j1", math.radians(100), timeout=3.0)
        assert info.value.node_id == 1
        assert wait_for(lambda: emulator[1].state == State.FAULT)
        assert emulator[1].error_code == 0x8611


def test_dropped_sdo_replies_are_retried_and_counted():
    def lossy(emulator):
        for n in range(1, 7):
            emulator[n].faults.sdo_drop_rate = 0.05  # the 5 %
    with emulated_arm(setup=lossy, seed=7) as (emulator, client):
        assert sum(client.sdo_retries.values()) > 0
        assert client.state("j1") == State.OPERATION_ENABLED


def test_delayed_sdo_replies_within_the_timeout_still_work():
    def slow(emulator):
        emulator[1].faults.sdo_delay_rate = 1.0
        emulator[1].faults.sdo_delay_s = 0.01
    with emulated_arm(setup=slow) as (emulator, client):
        assert emulator[1].sdo_replies_delayed > 5
        assert client.state("j1") == State.OPERATION_ENABLED


def test_a_drive_that_never_answers_sdo_fails_bring_up_by_name():
    def mute(emulator):
        emulator[2].faults.sdo_drop_rate = 1.0
    with emulated_arm(start_client=False, setup=mute) as (emulator, client):
        with pytest.raises(Cia402SdoTimeoutError) as info:
            client.start()
        assert info.value.node_id == 2


def test_fixed_pdo_mapping_falls_back_to_sdo():
    def fixed(emulator):
        emulator[1].faults.refuse_pdo_remap = True
    with emulated_arm(setup=fixed) as (emulator, client):
        assert not client.uses_pdo[1] and client.uses_pdo[2]
        assert client.move_to("j1", math.radians(72)) == pytest.approx(math.radians(72), abs=1e-4)


def test_counts_and_radians_round_trip_through_the_scaling():
    scaling = JointScaling(counts_per_rev=1000, gear_ratio=50.0, direction=-1,
                           zero_offset_counts=1234)
    assert scaling.to_counts(0.0) == 1234
    assert scaling.to_counts(2 * math.pi) == 1234 - 50000
    for rad in (-1.0, 0.0, 0.37, 3.0):
        assert scaling.to_rad(scaling.to_counts(rad)) == pytest.approx(rad, abs=1 / 50000 * 7)
    joint = JointSpec("j", 1, scaling, (0.1, 0.5))
    low, high = joint.limits_counts
    assert low < high  # the negative direction swapped them back into order
    with pytest.raises(ValueError):
        JointScaling(direction=2)
    with pytest.raises(Cia402ConfigError):
        JointSpec("j", 1, scaling, (0.5, 0.1))


def test_timeouts_are_given_per_client_and_unknown_ones_refused():
    client = Cia402Client(JOINTS, bus=can.Bus(interface="virtual", channel=channel()),
                          timeouts={"SDO_TIMEOUT": 0.07})
    try:
        assert client.SDO_TIMEOUT == 0.07 and Cia402Client.SDO_TIMEOUT == 0.3
        assert all(node.sdo.RESPONSE_TIMEOUT == 0.07 for node in client.nodes.values())
    finally:
        client.network.bus.shutdown()
    with pytest.raises(Cia402ConfigError, match="SDO_TIMOUT"):
        Cia402Client(JOINTS, timeouts={"SDO_TIMOUT": 0.07})


def test_a_manual_host_heartbeat_goes_out_when_due_on_the_given_clock():
    ch = channel()
    listener = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
    now = [0.0]
    client = Cia402Client(default_joints(), interface="virtual", channel=ch, now=lambda: now[0],
                          host_heartbeat="manual")
    try:
        client.connect()

        def beats() -> int:
            n = 0
            while (msg := listener.recv(0.05)) is not None:
                n += msg.arbitration_id == 0x700 + Cia402Client.HOST_NODE_ID
            return n

        client.beat()
        client.beat()  # not due again yet
        assert beats() == 1
        now[0] += Cia402Client.HOST_HEARTBEAT_PERIOD
        client.beat()
        assert beats() == 1
    finally:
        client.close()
        listener.shutdown()


def test_a_bus_that_echoes_our_own_frames_changes_nothing():
    """udp_multicast hands every frame back to its sender; a virtual bus can do the same. An
    RPDO echo taken for a received PDO would make canopen stop sending the controlword."""
    from firmware_iface.cia402 import Cia402Emulator

    from .cia402_helpers import START_COUNTS, FastClient

    ch = channel()
    with Cia402Emulator(channel=ch, initial_positions=START_COUNTS) as emulator:
        client = FastClient(JOINTS, interface="virtual", channel=ch, receive_own_messages=True)
        try:
            client.start()
            for _ in range(3):  # more set-points than canopen needs to call a PDO periodic
                client.move_to("j1", math.radians(72), timeout=5.0)
                client.move_to("j1", math.radians(68), timeout=5.0)
            assert emulator[1].received_targets[-1] == JOINTS[0].scaling.to_counts(math.radians(68))
        finally:
            client.close()
