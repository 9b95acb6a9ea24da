"""The non-blocking new-set-point handshake of the client, and its refusal of targets outside
the software limits: against a scripted wire (every frame and statusword under the test's
control), then against the emulated drives."""

from __future__ import annotations

import math

import can
import pytest

from firmware_iface.cia402 import Cia402Client, Cia402LimitError, Cia402TimeoutError
from firmware_iface.cia402.setpoints import CW_ENABLED, Setpoints
from firmware_iface.cia402.statemachine import CW_NEW_SETPOINT, SW_SETPOINT_ACK
from hal.clock import ManualClock

from .cia402_helpers import JOINTS, channel, emulated_arm, wait_for

RAISED = CW_ENABLED | CW_NEW_SETPOINT


class ScriptedWire:
    """Stands in for the handshake's three wire accesses (``setpoints.ProcessData``); the test
    says when a drive acknowledges."""

    def __init__(self) -> None:
        self.frames: list[tuple[int, str, int]] = []
        self.acknowledging: set[int] = set()

    def statusword(self, nid: int) -> int:
        return SW_SETPOINT_ACK if nid in self.acknowledging else 0

    def write_controlword(self, nid: int, word: int) -> None:
        self.frames.append((nid, "controlword", word))

    def stage_target(self, nid: int, counts: int) -> None:
        self.frames.append((nid, "target", counts))

    def take(self) -> list[tuple[int, str, int]]:
        frames, self.frames = self.frames, []
        return frames


@pytest.fixture
def wired(monkeypatch):
    """A client whose set-point handshakes run over the scripted wire, timed on a manual clock."""
    bus = can.Bus(interface="virtual", channel=channel())
    client = Cia402Client(JOINTS, bus=bus, timeouts={"SETPOINT_ACK_TIMEOUT": 0.05})
    wire = ScriptedWire()
    clock = ManualClock(100.0)
    monkeypatch.setattr(client, "setpoints", Setpoints(wire, client.waiter, client.timing,
                                                       client.supervision.report, client.check, clock.now))
    yield client, wire, clock
    bus.shutdown()


def counts(deg: float) -> int:
    return JOINTS[0].scaling.to_counts(math.radians(deg))


def test_a_set_point_only_starts_the_handshake(wired):
    client, wire, clock = wired
    sent = client.send_setpoint("j1", math.radians(80))  # returns though nobody acknowledged
    assert sent == counts(80)
    assert wire.take() == [(1, "target", counts(80)), (1, "controlword", RAISED)]
    assert client.setpoint_handshakes["j1"].counts == counts(80)
    client.poll_setpoints()  # not acknowledged yet: nothing to do
    assert wire.take() == []
    wire.acknowledging.add(1)
    client.poll_setpoints()
    assert wire.take() == [(1, "controlword", CW_ENABLED)]
    assert client.setpoint_handshakes == {}


def test_set_points_written_before_the_acknowledge_queue_and_the_latest_wins(wired):
    client, wire, _ = wired
    client.send_setpoint("j1", math.radians(80))
    wire.take()
    client.send_setpoint("j1", math.radians(81))
    client.send_setpoint("j1", math.radians(82))
    assert wire.take() == []  # nothing goes out while the drive has not acknowledged
    assert client.setpoint_handshakes["j1"].queued == counts(82)
    wire.acknowledging.add(1)
    client.poll_setpoints()
    # Bit 4 down, then the newest set-point with bit 4 up again; 81 deg never went out.
    assert wire.take() == [(1, "controlword", CW_ENABLED), (1, "target", counts(82)),
                           (1, "controlword", RAISED)]
    assert client.setpoint_handshakes["j1"].counts == counts(82)
    assert client.setpoint_handshakes["j1"].queued is None


def test_each_drive_has_its_own_handshake(wired):
    client, wire, _ = wired
    client.send_setpoint("j1", math.radians(80))
    client.send_setpoint("j2", math.radians(100))
    wire.take()
    wire.acknowledging.add(2)
    client.poll_setpoints()
    assert wire.take() == [(2, "controlword", CW_ENABLED)]
    assert set(client.setpoint_handshakes) == {"j1"}


def test_no_acknowledge_in_time_ends_the_handshake_and_is_a_timeout_naming_the_node(wired):
    client, wire, clock = wired
    client.send_setpoint("j2", math.radians(100))
    client.send_setpoint("j2", math.radians(101))  # queued, and dropped with the timeout
    wire.take()
    clock.advance(client.SETPOINT_ACK_TIMEOUT)  # not yet beyond it
    client.poll_setpoints()
    assert wire.take() == [] and "j2" in client.setpoint_handshakes
    clock.advance(client.SETPOINT_ACK_TIMEOUT * 0.5)
    client.poll_setpoints()  # reports, never raises
    assert wire.take() == [(2, "controlword", CW_ENABLED)]
    assert client.setpoint_handshakes == {}
    with pytest.raises(Cia402TimeoutError, match="set-point acknowledge") as caught:
        client.check()
    assert caught.value.node_id == 2


def test_targets_are_refused_outside_the_limits_compared_in_counts(wired):
    client, wire, _ = wired
    j1 = JOINTS[0]
    low, high = j1.limits_rad
    low_counts, high_counts = j1.limits_counts
    # A target clipped to a limit is that limit's count, whatever the float round trip does.
    assert client.target_counts("j1", high) == high_counts
    assert client.target_counts("j1", low) == low_counts
    one_count = 1.0 / j1.scaling.counts_per_rad
    for outside in (high + one_count, low - one_count, high + 1.0):
        with pytest.raises(Cia402LimitError, match="outside the software limits") as caught:
            client.send_setpoint("j1", outside)
        assert caught.value.node_id == 1
    assert wire.take() == []  # refused before the wire
    assert client.setpoint_handshakes == {}


def test_against_the_drives_a_write_returns_at_once_and_a_poll_completes_it():
    with emulated_arm() as (emulator, client):
        sent = client.send_setpoint("j1", math.radians(75))
        assert "j1" in client.setpoint_handshakes  # returned before any acknowledge was looked at

        def completed() -> bool:
            client.poll_setpoints()
            return not client.setpoint_handshakes
        assert wait_for(completed, 10.0)
        assert wait_for(lambda: emulator[1].controlword & CW_NEW_SETPOINT == 0, 10.0)
        assert emulator[1].target == sent
        client.wait_reached(["j1"], timeout=2.0)
        assert client.read()["j1"] == pytest.approx(math.radians(75), abs=1e-4)


def test_against_the_drives_a_silent_acknowledge_is_a_timeout_naming_the_node():
    with emulated_arm() as (emulator, client):
        with emulator.lock:
            emulator[2].mode = 0  # out of profile position mode: set-points are not acknowledged
        clock = ManualClock()
        client.setpoints.clock = clock.now  # the handshake's age, on a clock the test moves
        client.send_setpoint("j2", math.radians(130))
        assert wait_for(lambda: emulator[2].controlword & CW_NEW_SETPOINT, 10.0)  # the drive has it
        client.poll_setpoints()
        assert "j2" in client.setpoint_handshakes  # not acknowledged, not yet timed out
        clock.advance(client.SETPOINT_ACK_TIMEOUT * 1.2)
        client.poll_setpoints()
        with pytest.raises(Cia402TimeoutError) as caught:
            client.read()
        assert caught.value.node_id == 2
        assert wait_for(lambda: emulator[2].controlword & CW_NEW_SETPOINT == 0, 10.0)
