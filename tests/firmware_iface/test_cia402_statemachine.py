"""Every controlword command from every state, on the emulated drive, against CiA 402."""

from __future__ import annotations

import pytest
from canopen.profiles.p402 import State402

from firmware_iface.cia402 import Cia402Emulator, State
from firmware_iface.cia402.statemachine import CONTROLWORD, TRANSITIONS, Command, next_command, state_from_statusword
from hal.clock import ManualClock

from .cia402_helpers import channel, sdo_download

S = State
SHUTDOWN, SWITCH_ON, ENABLE, DISABLE_VOLTAGE, QUICK_STOP, FAULT_RESET = (
    0x06, 0x07, 0x0F, 0x00, 0x02, 0x80)
# Written from the standard's figure, independently of statemachine.TRANSITIONS; a missing
# entry means "no transition". Quick stop option code 6 (stay in QUICK STOP ACTIVE).
EXPECTED = {
    (S.SWITCH_ON_DISABLED, SHUTDOWN): S.READY_TO_SWITCH_ON,  # 2
    (S.READY_TO_SWITCH_ON, SWITCH_ON): S.SWITCHED_ON,  # 3
    (S.READY_TO_SWITCH_ON, ENABLE): S.OPERATION_ENABLED,  # 3 + 4
    (S.READY_TO_SWITCH_ON, DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,  # 7
    (S.READY_TO_SWITCH_ON, QUICK_STOP): S.SWITCH_ON_DISABLED,  # 7
    (S.SWITCHED_ON, ENABLE): S.OPERATION_ENABLED,  # 4
    (S.SWITCHED_ON, SHUTDOWN): S.READY_TO_SWITCH_ON,  # 6
    (S.SWITCHED_ON, DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,  # 10
    (S.SWITCHED_ON, QUICK_STOP): S.SWITCH_ON_DISABLED,  # 10
    (S.OPERATION_ENABLED, SWITCH_ON): S.SWITCHED_ON,  # 5 (disable operation)
    (S.OPERATION_ENABLED, SHUTDOWN): S.READY_TO_SWITCH_ON,  # 8
    (S.OPERATION_ENABLED, DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,  # 9
    (S.OPERATION_ENABLED, QUICK_STOP): S.QUICK_STOP_ACTIVE,  # 11
    (S.QUICK_STOP_ACTIVE, DISABLE_VOLTAGE): S.SWITCH_ON_DISABLED,  # 12
    (S.QUICK_STOP_ACTIVE, ENABLE): S.OPERATION_ENABLED,  # 16
    (S.FAULT, FAULT_RESET): S.SWITCH_ON_DISABLED,  # 15
}
COMMANDS = (SHUTDOWN, SWITCH_ON, ENABLE, DISABLE_VOLTAGE, QUICK_STOP, FAULT_RESET)


@pytest.fixture(scope="module")
def drive():
    with Cia402Emulator(node_ids=[1], channel=channel(), clock=ManualClock()) as emulator:
        emulator.on_frame(0x000, bytes([0x01, 1]))  # OPERATIONAL, as a host would
        yield emulator, emulator[1]


@pytest.mark.parametrize("state", list(State), ids=lambda s: s.name)
@pytest.mark.parametrize("controlword", COMMANDS, ids=lambda c: f"cw{c:04X}")
def test_every_command_from_every_state(drive, state, controlword):
    emulator, d = drive
    d.force_state(state)
    d.controlword = 0  # so that a fault reset sees a rising edge of bit 7
    emulator.on_frame(0x601, sdo_download(0x6040, 0, controlword, size=2))
    assert emulator.frame_errors == 0
    expected = EXPECTED.get((state, controlword), state)
    assert d.state == expected
    # The statusword says so in our table and in canopen's.
    assert state_from_statusword(d.statusword) == expected
    mask, bits = State402.SW_MASK[expected.value]
    assert d.statusword & mask == bits


def test_automatic_transitions_happen_on_the_next_tick(drive):
    emulator, d = drive
    d.force_state(State.FAULT_REACTION_ACTIVE)
    emulator.advance(0.005)
    assert d.state == State.FAULT
    d.force_state(State.NOT_READY_TO_SWITCH_ON)
    emulator.advance(0.005)
    assert d.state == State.SWITCH_ON_DISABLED


@pytest.mark.parametrize("start", [S.SWITCH_ON_DISABLED, S.READY_TO_SWITCH_ON, S.SWITCHED_ON,
                                   S.QUICK_STOP_ACTIVE, S.FAULT], ids=lambda s: s.name)
def test_client_path_through_the_table_reaches_operation_enabled(start):
    state, steps = start, 0
    while state != S.OPERATION_ENABLED:
        command = next_command(state, S.OPERATION_ENABLED)
        state = TRANSITIONS[(state, command)][0]
        steps += 1
        assert steps < 5
    assert CONTROLWORD[Command.ENABLE_OPERATION] == 0x0F


def test_no_path_into_states_only_the_drive_enters():
    assert next_command(S.OPERATION_ENABLED, S.FAULT) is None
    assert next_command(S.SWITCH_ON_DISABLED, S.NOT_READY_TO_SWITCH_ON) is None
