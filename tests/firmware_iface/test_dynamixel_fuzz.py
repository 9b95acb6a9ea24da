"""Random and mutated bytes into every decoder: only our typed errors, never a hang."""

from __future__ import annotations

import random
import struct

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_iface.dynamixel import protocol
from firmware_iface.dynamixel.client import DynamixelClient
from firmware_iface.dynamixel.control_table import X_SERIES_TABLE
from firmware_iface.dynamixel.emulator import DynamixelChainEmulator
from firmware_iface.dynamixel.errors import DynamixelError
from firmware_iface.dynamixel.protocol import Packet, PacketDecoder
from hal.clock import ManualClock

FUZZ = settings(max_examples=150, deadline=None)


def drain(decoder: PacketDecoder, chunk: bytes) -> list[Packet]:
    """Feed one chunk and pull until the decoder wants more; bounded, so a hang fails."""
    decoder.feed(chunk)
    packets = []
    for _ in range(len(chunk) + decoder.pending + 2):
        try:
            packet = decoder.next_packet()
        except DynamixelError:
            continue
        if packet is None:
            return packets
        packets.append(packet)
    raise AssertionError("decoder made no progress")


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    edges = sorted({0, len(data), *(c % (len(data) + 1) for c in cuts)})
    return [data[a:b] for a, b in zip(edges, edges[1:])]


valid_frames = st.builds(
    protocol.encode_packet, st.integers(0, 0xFC), st.sampled_from(sorted(protocol.INSTRUCTION_NAMES)),
    st.binary(max_size=24),
)


@st.composite
def mutated_streams(draw) -> bytes:
    data = bytearray(b"".join(draw(st.lists(valid_frames, min_size=1, max_size=4))))
    for _ in range(draw(st.integers(0, 6))):
        kind = draw(st.sampled_from(["flip", "delete", "insert", "header"]))
        at = draw(st.integers(0, max(0, len(data) - 1)))
        if kind == "flip" and data:
            data[at] ^= draw(st.integers(1, 255))
        elif kind == "delete" and data:
            del data[at]
        elif kind == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=4))
        else:
            data[at:at] = protocol.HEADER  # a header in the middle of something else
    return bytes(data)


@FUZZ
@given(st.binary(max_size=300), st.lists(st.integers(0, 300), max_size=8))
def test_random_bytes(data, cuts):
    decoder = PacketDecoder()
    for chunk in chunked(data, cuts):
        drain(decoder, chunk)


@FUZZ
@given(mutated_streams(), st.lists(st.integers(0, 200), max_size=8))
def test_mutated_frames(data, cuts):
    decoder = PacketDecoder()
    for chunk in chunked(data, cuts):
        for packet in drain(decoder, chunk):
            try:
                protocol.decode_status(packet)
            except DynamixelError:
                pass


@FUZZ
@given(st.integers(0, 0xFF), st.integers(0, 0xFF), st.binary(max_size=40))
def test_emulator_answers_any_instruction_without_raising(device_id, instruction, params):
    emulator = DynamixelChainEmulator(ids=[1, 2], clock=ManualClock())
    try:
        for reply in emulator.handle(Packet(device_id, instruction, params)):
            decoder = PacketDecoder()
            decoder.feed(reply)
            assert protocol.decode_status(decoder.next_packet()).id <= protocol.MAX_ID
    finally:
        emulator.close()


class ScriptedPort:
    """A serial port whose replies are whatever hypothesis makes up."""

    def __init__(self, chunks: list[bytes]) -> None:
        self.chunks, self.timeout = list(chunks), 0.0

    @property
    def in_waiting(self) -> int:
        return len(self.chunks[0]) if self.chunks else 0

    def read(self, size: int = 1) -> bytes:
        return self.chunks.pop(0) if self.chunks else b""

    def write(self, data: bytes) -> int:
        return len(data)

    def flush(self) -> None: ...
    def reset_input_buffer(self) -> None: ...
    def close(self) -> None: ...


replies = st.one_of(
    st.binary(max_size=40),
    mutated_streams(),
    st.builds(protocol.status, st.just(1), st.integers(0, 0xFF), st.binary(max_size=6)),
)


@FUZZ
@given(st.lists(replies, max_size=6))
def test_client_raises_only_typed_errors(chunks):
    client = DynamixelClient("fuzz://", timeout_s=0.001, retries=1, open_port=lambda *a, **k: ScriptedPort(chunks))
    try:
        client.broadcast_ping()
        client.read(1, 132, 4)
        client.ping(1)
    except DynamixelError:
        pass  # anything else propagates and fails the test


# --- seeded: 100,000 packets of every instruction into one chain ------------------------------

ITEMS = list(X_SERIES_TABLE.registers.values())


def random_packet(rng: random.Random) -> bytes:
    """A frame of any Protocol 2.0 instruction, valid or mangled: the servos' own rules must
    answer it, never an exception."""
    device = rng.choice((1, 2, 3, protocol.BROADCAST_ID, rng.randrange(0xFD)))
    reg = rng.choice(ITEMS)
    value = rng.getrandbits(8 * reg.size).to_bytes(reg.size, "little")
    kind = rng.randrange(12)
    if kind == 0:
        frame = protocol.write(device, reg.address, value)
    elif kind == 1:
        length = rng.choice((reg.size, 0, 700))
        frame = protocol.encode_packet(device, protocol.READ, struct.pack("<HH", reg.address, length))
    elif kind == 2:
        frame = protocol.sync_read([1, 2, 3], reg.address, rng.choice((reg.size, 300)), fast=rng.random() < 0.5)
    elif kind == 3:
        frame = protocol.bulk_read([(i, rng.choice(ITEMS).address, rng.randint(0, 8)) for i in (3, 1)],
                                   fast=rng.random() < 0.5)
    elif kind == 4:
        frame = protocol.sync_write(reg.address, reg.size, {1: value, 2: value})
    elif kind == 5:
        frame = protocol.bulk_write([(1, reg.address, value), (3, 116, rng.randbytes(4))])
    elif kind == 6:
        frame = protocol.reg_write(device, reg.address, value) if rng.random() < 0.7 else protocol.action(device)
    elif kind == 7:
        frame = protocol.factory_reset(device, rng.choice((0xFF, 0x01, 0x02, rng.randrange(256))))
    elif kind == 8:
        frame = rng.choice((protocol.reboot(device), protocol.clear_multi_turn(device), protocol.ping(device)))
    elif kind == 9:
        frame = protocol.write(rng.choice((1, 2, 3)), 64, bytes([rng.choice((0, 1, 1, 2))]))
    elif kind == 10:
        frame = protocol.encode_packet(device, rng.randrange(256), rng.randbytes(rng.randint(0, 20)))
    else:
        frame = protocol.write(device, reg.address, rng.randbytes(rng.randint(1, 9)))
    if rng.random() < 0.2:  # mangled on the line
        data = bytearray(frame)
        data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        frame = bytes(data)
    return frame


def fuzz_chain(n: int, seed: int) -> DynamixelChainEmulator:
    rng = random.Random(seed)
    clock = ManualClock()
    chain = DynamixelChainEmulator(ids=[1, 2, 3], clock=clock, log_limit=1000)
    for _ in range(n):
        clock.advance(rng.choice((0.0, 1e-3, 0.05)))
        for frame in chain.feed(random_packet(rng)):
            decoder = PacketDecoder()
            decoder.feed(frame)
            protocol.decode_status(decoder.next_packet())  # every reply a sound status packet
    return chain


def test_100000_random_packets_leave_the_chain_answering_a_ping_and_a_read():
    chain = fuzz_chain(100_000, seed=2024)
    try:
        assert chain.handler_faults == {}, chain.last_handler_fault
        assert len(chain.goal_log) <= 1000 and len(chain.refusals) == 1000 < chain.refusals.total
        pings = [protocol.decode_status(p) for p in _decoded(chain.feed(protocol.ping(protocol.BROADCAST_ID)))]
        assert pings and {p.error_number for p in pings} == {0}
        device = pings[0].id
        for servo in chain.servos:
            servo.reboot()  # RAM defaults again, Status Return Level 2 included
        # Factory resets leave several servos at id 1: each of them answers, one after the other.
        reads = [protocol.decode_status(p) for p in _decoded(chain.feed(protocol.read(device, 0, 2)))]
        assert len(reads) == sum(s.id == device for s in chain.servos) >= 1
        assert {(r.error_number, r.params) for r in reads} == {(0, struct.pack("<H", 1020))}
    finally:
        chain.close()


def _decoded(frames) -> list[Packet]:
    decoder = PacketDecoder()
    for frame in frames:
        decoder.feed(frame)
    return list(decoder)


# --- the two crash sequences of the issue, as the e-manual has them -----------------------------


def test_the_crash_sequences_are_refused_with_a_data_range_error_and_the_chain_serves_on():
    chain = DynamixelChainEmulator(ids=[1, 2], clock=ManualClock())
    try:
        sequences = [
            [(protocol.write(1, 48, b"\xff\xff\xff\xff"), 4), (protocol.write(1, 52, b"\xff\xff\xff\xff"), 4),
             (protocol.write(1, 116, struct.pack("<i", 100)), 0)],
            [(protocol.write(1, 112, b"\xff\xff\xff\xff"), 4), (protocol.write(1, 64, b"\x01"), 0),
             (protocol.write(1, 116, struct.pack("<i", 4000)), 0)],
        ]
        for sequence in sequences:
            for frame, error in sequence:
                (reply,) = [protocol.decode_status(p) for p in _decoded(chain.feed(frame))]
                assert reply.error_number == error
        assert chain.handler_faults == {} and chain.servo(1).get("goal_position") == 4000
        assert chain.servo(1).get("profile_velocity") == 0 and chain.servo(1).get("max_position_limit") == 4095
    finally:
        chain.close()
