"""Two inputs the fuzz campaign (benchmarks/fuzz_decoders.py) found, kept as regressions."""

from __future__ import annotations

import struct

import can
import pytest
from canopen.objectdictionary import ObjectDictionaryError

from firmware_iface.cia402 import Cia402Emulator
from firmware_iface.cia402.errors import Cia402SdoTimeoutError
from hal.clock import ManualClock

from .cia402_helpers import JOINTS, FastClient, channel, sdo_download, sdo_upload


def test_an_extended_cob_id_is_refused_and_the_other_drive_keeps_answering():
    ch = channel()
    with Cia402Emulator(node_ids=[1, 2], channel=ch, clock=ManualClock()) as emulator:
        host = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
        try:
            emulator.on_frame(0x601, sdo_download(0x1400, 1, 0x20000201))
            abort = host.recv(1.0)
            assert abort is not None and abort.arbitration_id == 0x581 and abort.data[0] == 0x80
            assert struct.unpack_from("<I", abort.data, 4)[0] == 0x06090030  # value range
            emulator.on_frame(0x602, sdo_upload(0x1000, 0))
            reply = host.recv(1.0)
            assert reply is not None and reply.arbitration_id == 0x582 and reply.data[0] & 0xE0 == 0x40
        finally:
            host.shutdown()


def test_an_sdo_reply_of_the_wrong_size_is_retried_then_a_typed_timeout():
    """canopen decodes an expedited upload that says 2 bytes for a 32-bit object (`581: 4B 64
    60 00 34 12 00 00`, found by the campaign) with an ObjectDictionaryError; the client takes
    it as a malformed reply, retries, and ends in its own typed error."""
    client = FastClient(JOINTS, interface="virtual", channel=channel())  # no drive on this bus
    attempts = []

    def malformed_reply() -> int:
        attempts.append(1)
        raise ObjectDictionaryError("Mismatch between expected and actual data size")

    with pytest.raises(Cia402SdoTimeoutError, match="read 0x6064"):
        client.sdo.call(1, "read 0x6064:0", malformed_reply)
    assert len(attempts) == client.SDO_ATTEMPTS and client.sdo_retries[1] == client.SDO_ATTEMPTS
