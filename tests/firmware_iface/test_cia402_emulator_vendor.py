"""The emulated drive serves any vendor's file: objects without a default hold what a drive
of the profile holds (and it says so), and a fault inside its tick is counted and logged
while the drives keep ticking."""

from __future__ import annotations

import logging
from pathlib import Path

import can

from firmware_iface.cia402 import Cia402Emulator
from hal.clock import ManualClock

from .cia402_helpers import channel, sdo_reply, sdo_upload

CORPUS = Path(__file__).parent / "data" / "vendor_eds"


def test_an_object_without_a_default_answers_the_profiles_value_and_the_drive_says_so(caplog):
    ch = channel()
    caplog.set_level(logging.INFO, logger="firmware_iface.cia402.emulator")
    # maxon's EPOS2 file gives 0x6502 (supported drive modes) no default
    with Cia402Emulator(node_ids=[1], channel=ch, clock=ManualClock(), eds=CORPUS / "maxon_epos2_347717.eds") \
            as emulator:
        host = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
        try:
            answer = sdo_reply(emulator, host, sdo_upload(0x6502))
        finally:
            host.shutdown()
        assert answer[0] == 0x43 and int.from_bytes(answer[4:8], "little") == 0x21  # PP and homing
        assert emulator[1].supplied_defaults[(0x6502, 0)] == 0x21
    assert "0x6502:0=33" in caplog.text


def test_a_fault_inside_a_tick_is_counted_and_logged_and_the_next_tick_runs(caplog):
    with Cia402Emulator(node_ids=[1, 2], channel=channel(), clock=ManualClock()) as emulator:
        drive = emulator[1]
        ticks = []
        real_tick = drive.tick

        def failing_tick(now):
            ticks.append(now)
            if len(ticks) == 1:
                raise ZeroDivisionError("a bug in a drive's firmware model")
            real_tick(now)
        drive.tick = failing_tick
        with caplog.at_level(logging.ERROR, logger="firmware_iface.cia402.emulator"):
            emulator.advance(emulator.TICK_S)
            emulator.advance(emulator.TICK_S)
        assert emulator.tick_errors == 1 and isinstance(emulator.last_tick_error, ZeroDivisionError)
        assert len(ticks) == 2  # ticking went on
        assert emulator[2]._last_tick == emulator.clock.now()  # the other drive ticked both times
        assert "node 1's tick failed" in caplog.text and "ZeroDivisionError" in caplog.text
