"""The emulated STS3215 chain never dies: any bytes, any packet, and it still answers."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_iface.feetech import FeetechChainEmulator, protocol
from firmware_iface.feetech.protocol import PacketDecoder
from hal.clock import ManualClock

_instructions = st.sampled_from(sorted(protocol.INSTRUCTION_NAMES)) | st.integers(0, 255)
_packets = st.builds(
    lambda device, instruction, params: protocol.encode_packet(device, instruction, params),
    st.integers(0, protocol.BROADCAST_ID), _instructions, st.binary(max_size=24),
)
_chunks = st.lists(_packets | st.binary(max_size=40), max_size=12)


def _replies(chain: FeetechChainEmulator, data: bytes) -> list[protocol.Packet]:
    decoder = PacketDecoder()
    for frame in chain.feed(data):
        decoder.feed(frame)
    return list(decoder)  # every reply a sound frame: the decoder raises on any other


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(chunks=_chunks)
def test_any_input_leaves_the_chain_answering(chunks):
    clock = ManualClock()
    chain = FeetechChainEmulator(ids=[1, 2], clock=clock, log_limit=100)
    try:
        for chunk in chunks:
            clock.advance(0.01)
            _replies(chain, chunk)
        chain.line_quiet()
        assert chain.handler_faults == {}, chain.last_handler_fault
        for servo in chain.servos:
            servo.saved_eeprom[5] = servo.id  # a fuzzed id change is not what is tested here
            servo.power_cycle()
        answers = _replies(chain, b"".join(protocol.read(s.id, 3, 2) for s in chain.servos))
        assert [(a.id, a.params) for a in answers] == [(s.id, b"\x09\x03") for s in chain.servos]
    finally:
        chain.close()


def test_a_fault_of_the_emulator_is_counted_and_the_chain_serves_on(monkeypatch):
    chain = FeetechChainEmulator(ids=[1, 2], clock=ManualClock())
    try:
        def broken(address: int, length: int) -> bytes:
            raise IndexError("a bug in the emulator")

        monkeypatch.setattr(chain.servo(1), "read", broken)
        assert _replies(chain, protocol.read(1, 56, 2)) == []  # no reply: the host sees a timeout
        assert chain.handler_faults == {"IndexError": 1} and isinstance(chain.last_handler_fault, IndexError)
        assert [a.id for a in _replies(chain, protocol.ping(2))] == [2]
    finally:
        chain.close()
