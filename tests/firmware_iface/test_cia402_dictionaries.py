"""The client brought up against drives serving each dictionary of the matrix: it moves a
joint, and says in negotiated() what it adapted; a drive without a mandatory object is
refused in one line naming the node and the object."""

from __future__ import annotations

import math

import pytest

from firmware_iface.cia402 import Cia402ConfigError, Cia402Emulator, State, od

from .cia402_helpers import DICTIONARIES, JOINTS, REFUSED, FastClient, channel, emulated_arm, write_dictionary


@pytest.fixture(scope="module")
def eds_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("eds")


@pytest.mark.parametrize("name", sorted(DICTIONARIES))
def test_bring_up_moves_a_joint_and_says_what_it_adapted(name, eds_dir):
    path = write_dictionary(name, eds_dir)
    with emulated_arm(eds=path) as (emulator, client):
        assert {client.state(j.name) for j in JOINTS} == {State.OPERATION_ENABLED}
        reached = client.move_to("j1", math.radians(75), timeout=2.0)
        assert reached == pytest.approx(math.radians(75), abs=1e-3)
        notes = client.negotiated[1]
        for key, text in DICTIONARIES[name][1].items():
            assert notes.get(key) == text, (key, notes)
        pdo_by_sdo = notes["pdo"].startswith("SDO only")
        assert client.uses_pdo[1] is not pdo_by_sdo
        if pdo_by_sdo:  # consistent: the drive has neither PDO enabled
            assert emulator[1].rpdo_number(0x201) is None
            assert emulator[1].od_int(0x1800, 1) & 0x80000000


def test_without_an_event_timer_the_drive_sends_tpdos_only_on_sync(eds_dir):
    path = write_dictionary("no_event_timer", eds_dir)
    with emulated_arm(eds=path) as (emulator, client):
        assert emulator[1].od_int(0x1800, 2) == 1
        client.move_to("j1", math.radians(72), timeout=2.0)


def test_a_guarded_drive_faults_when_the_host_stops_guarding(eds_dir):
    path = write_dictionary("guarding", eds_dir)
    with emulated_arm(eds=path) as (emulator, client):
        assert emulator[1].od_int(0x100C) > 0 and emulator[1].od_int(0x100D) > 0
        assert client.heard_from("j1")
        client.stop_host_heartbeat()
        assert _wait(lambda: emulator[1].state == State.FAULT, 2.0)
        assert emulator[1].emcy_sent[-1] == 0x8130


def _wait(predicate, timeout):
    from .cia402_helpers import wait_for
    return wait_for(predicate, timeout)


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_a_drive_without_a_mandatory_object_is_refused_in_one_line(name, eds_dir):
    path = write_dictionary(name, eds_dir)
    with pytest.raises(Cia402ConfigError) as caught:
        FastClient(JOINTS, interface="virtual", channel=channel(), eds_path=path)
    message = str(caught.value)
    assert "\n" not in message and "node 1" in message and REFUSED[name][1] in message


def test_an_unreadable_file_is_refused_naming_it(tmp_path):
    bad = tmp_path / "drive.eds"
    bad.write_text("[1000]\nParameterName=x\nObjectType=0x7\nDataType=zz\n")
    with pytest.raises(Cia402ConfigError, match="drive.eds"):
        od.load(bad, 1)
    with pytest.raises(Cia402ConfigError, match="no such"):
        Cia402Emulator(eds=tmp_path / "missing.eds")


def test_an_abort_during_bring_up_names_the_node_and_the_object(eds_dir):
    """A drive whose file promises 0x6081 but whose firmware refuses it: the client's own
    copy says it is there, the drive aborts, and bring-up ends in one typed line."""
    path = write_dictionary("ours", eds_dir)

    def refuse(emulator):
        del emulator[1].node.object_dictionary[0x1017]  # the drive lacks what the file lists

    from firmware_iface.cia402 import Cia402SdoError
    with pytest.raises(Cia402SdoError) as caught:
        with emulated_arm(eds=path, setup=refuse):
            pass
    assert caught.value.node_id == 1 and "0x1017" in str(caught.value)
    assert caught.value.abort_code == 0x06020000
