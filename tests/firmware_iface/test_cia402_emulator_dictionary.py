"""The emulated drive answers exactly its dictionary: absent objects and sub-indices, access,
mappability, value ranges and COB-IDs as CiA 301 has a drive refuse them; the error register
agrees with the EMCYs; logs stay bounded; homing on the current position."""

from __future__ import annotations

import struct

import can
import pytest

from firmware_iface.cia402 import Cia402Emulator, State
from firmware_iface.cia402.logs import RecentLog
from firmware_iface.cia402.statemachine import SW_HOMING_ATTAINED
from hal.clock import ManualClock

from .cia402_helpers import channel, sdo_download, sdo_reply, sdo_upload, write_dictionary


@pytest.fixture
def rig():
    ch = channel()
    with Cia402Emulator(node_ids=[1], channel=ch, clock=ManualClock(),
                        encoder_offsets={1: 500}, initial_positions={1: 1000}) as emulator:
        host = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
        try:
            yield emulator, emulator[1], host
        finally:
            host.shutdown()


def reply(emulator, host, request):
    return sdo_reply(emulator, host, request)


def abort_code(data):
    assert data[0] == 0x80, data.hex()
    return struct.unpack_from("<I", data, 4)[0]


@pytest.mark.parametrize("index, sub, code", [
    (0x607D, 3, 0x06090011), (0x607D, 255, 0x06090011), (0x1800, 4, 0x06090011),
    (0x2000, 0, 0x06020000), (0x6040, 1, 0x06090011)])
def test_what_the_dictionary_lacks_aborts(rig, index, sub, code):
    emulator, _, host = rig
    assert abort_code(reply(emulator, host, sdo_upload(index, sub))) == code


@pytest.mark.parametrize("index, sub, value, size, code", [
    (0x6041, 0, 1, 2, 0x06010002),  # read-only
    (0x605A, 0, 9, 2, 0x06090031),  # above the file's HighLimit
    (0x605A, 0, -1, 2, 0x06090032),  # below its LowLimit
    (0x1400, 1, 0x12345, 4, 0x06090030),  # a 29-bit identifier without bit 29
    (0x1400, 1, 0x20000201, 4, 0x06090030),  # bit 29: 29-bit frames, not spoken here
    (0x1400, 1, 0x301, 4, 0x08000000),  # a valid PDO's identifier cannot change
    (0x1600, 1, 0x60650020, 4, 0x06040041),  # 0x6065 is not mappable
])
def test_writes_are_refused_as_the_dictionary_and_cia_301_say(rig, index, sub, value, size, code):
    emulator, _, host = rig
    assert abort_code(reply(emulator, host, sdo_download(index, sub, value, size))) == code


def test_the_error_register_reads_what_the_emcy_said(rig):
    emulator, d, host = rig
    emulator.on_frame(0x000, bytes([0x01, 1]))
    emulator.on_frame(0x201, b"\x0f\x00")  # too short for the RPDO's mapping
    register = d.emcy_sent[-1], d.error_register
    assert register[0] == 0x8210 and register[1] & 0x10
    data = reply(emulator, host, sdo_upload(0x1001))
    assert data[4] == d.error_register != 0


def test_a_file_without_0x605a_decelerates_and_switches_off(tmp_path):
    path = write_dictionary("no_quick_stop_option", tmp_path)
    with Cia402Emulator(node_ids=[1], channel=channel(), clock=ManualClock(), eds=path) as emulator:
        d = emulator[1]
        emulator.on_frame(0x000, bytes([0x01, 1]))
        emulator.advance(0.01)
        for cw in (0x06, 0x0F, 0x02):
            emulator.on_frame(0x601, sdo_download(0x6040, 0, cw, 2))
        emulator.advance(0.05)
        assert d.state == State.SWITCH_ON_DISABLED


def test_homing_on_the_current_position_reads_the_home_offset(rig):
    emulator, d, host = rig
    assert d.position_actual == 1500  # 1000 physical + 500 encoder offset
    emulator.on_frame(0x601, sdo_download(0x607C, 0, 42))
    emulator.on_frame(0x601, sdo_download(0x6060, 0, 6, 1))
    emulator.on_frame(0x000, bytes([0x01, 1]))
    emulator.advance(0.01)
    for cw in (0x06, 0x0F, 0x1F):
        emulator.on_frame(0x601, sdo_download(0x6040, 0, cw, 2))
    assert d.statusword & SW_HOMING_ATTAINED and d.position_actual == 42
    assert d.demand() == 1000  # the physical joint did not move
    assert abort_code(reply(emulator, host, sdo_download(0x6098, 0, 1, 1))) == 0x06090030  # a search method
    assert d.homings == 1


def test_logs_keep_only_their_newest_entries():
    log: RecentLog[int] = RecentLog(maxlen=3)
    for n in range(10):
        log.append(n)
    assert log == [7, 8, 9] and log.total == 10
