"""Random and mutated CAN frames: only our typed errors come out, and nothing hangs."""

from __future__ import annotations

import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_iface.cia402 import Cia402Emulator, Cia402Error, State, codec
from firmware_iface.cia402.statemachine import state_from_statusword
from hal.clock import ManualClock

from .cia402_helpers import channel, emulated_arm, sdo_download, sdo_upload

VALID = [
    (0x000, bytes([0x01, 0])),
    (0x000, bytes([0x81, 1])),
    (0x601, sdo_download(0x6040, 0, 0x0F, 2)),
    (0x601, sdo_download(0x607A, 0, 123456)),
    (0x601, sdo_download(0x1600, 0, 2, 1)),
    (0x601, sdo_upload(0x6041)),
    (0x201, bytes([0x1F, 0x00, 0x10, 0x27, 0x00, 0x00])),
    (0x77F, bytes([0x05])),
    (0x181, bytes([0x37, 0x06, 0, 0, 0, 0])),
    (0x081, codec.encode_emcy(0x2310, 0x03)),
    (0x701, bytes([0x05])),
]


@st.composite
def frames(draw):
    if draw(st.booleans()):
        can_id, data = draw(st.sampled_from(VALID))
        data = bytearray(data)
        for _ in range(draw(st.integers(0, 3))):
            if data and draw(st.booleans()):
                data[draw(st.integers(0, len(data) - 1))] = draw(st.integers(0, 255))
            else:
                data = data[:draw(st.integers(0, len(data)))]
        return can_id, bytes(data)
    can_id = draw(st.one_of(st.sampled_from([0x000, 0x081, 0x181, 0x201, 0x581, 0x601,
                                             0x701, 0x77F]), st.integers(0, 0x7FF)))
    return can_id, draw(st.binary(max_size=8))


FUZZ = settings(max_examples=150, deadline=1000,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def emulator():
    with Cia402Emulator(node_ids=[1, 2], channel=channel(), clock=ManualClock()) as emu:
        yield emu


@FUZZ
@given(batch=st.lists(frames(), max_size=12))
def test_emulator_survives_any_frames(emulator, batch):
    for can_id, data in batch:
        emulator.on_frame(can_id, data)  # must not raise at all
    emulator.advance(0.02)
    for drive in emulator.drives.values():
        assert isinstance(drive.state, State)
        assert state_from_statusword(drive.statusword) == drive.state
    assert emulator.last_frame_error is None or isinstance(emulator.last_frame_error, Cia402Error)


@FUZZ
@given(can_id=st.integers(0, 0x7FF), data=st.binary(max_size=8))
def test_codec_decoders_raise_only_typed_errors(can_id, data):
    for decode in (lambda: codec.decode_nmt(data),
                   lambda: codec.decode_heartbeat(codec.node_of(can_id), data),
                   lambda: codec.decode_emcy(codec.node_of(can_id), data),
                   lambda: codec.check_sdo_length(1, data),
                   lambda: codec.decode_mapping_entry(1, int.from_bytes(data[:4], "little")),
                   lambda: codec.cob_id_of(1, int.from_bytes(data[:4], "little"))):
        try:
            decode()
        except Cia402Error:
            pass


def test_client_decoding_survives_any_frames():
    with emulated_arm() as (emulator, client):
        # Every loop here is bounded, so a frame cannot hang the client; no clock is needed.
        @settings(max_examples=150, deadline=None)
        @given(batch=st.lists(frames(), max_size=8))
        def run(batch):
            for can_id, data in batch:
                # Straight into the client's network, as its notifier thread would.
                client.network.notify(can_id, bytearray(data), time.time())
            for _ in range(10):
                try:
                    client.check()
                    break
                except Cia402Error:
                    pass
        run()
        assert client.frame_errors > 0
