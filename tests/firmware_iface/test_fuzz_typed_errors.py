"""Small hypothesis runs of the fuzz campaign (benchmarks/fuzz_decoders.py runs 100,000 inputs
per decoder): only typed errors come out of the decoders it found faults in, and the servo
chain keeps serving. The two crash sequences of the issue are explicit regression tests."""

from __future__ import annotations

import io
import json
import os
import struct
import tarfile
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_iface.dynamixel import protocol
from firmware_iface.dynamixel.client import DynamixelClient
from firmware_iface.dynamixel.control_table import X_SERIES_TABLE
from firmware_iface.dynamixel.emulator import DynamixelChainEmulator
from firmware_iface.dynamixel.errors import DynamixelError, StatusError
from firmware_iface.dynamixel.protocol import PacketDecoder
from hal.clock import ManualClock
from hal.config_schema import ConfigError
from tests.pointing.run_helpers import checkpoint_meta
from tests.timing import wait_until

FUZZ = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
INT32_MAX = 2**31 - 1
OLD_RUN = Path(__file__).parents[1] / "pointing" / "data" / "old-build-6d007b5-run.tar.gz"


def statuses(frames: list[bytes]) -> list[protocol.StatusPacket]:
    """Every frame the chain sent, each one status packet with a valid CRC."""
    out = []
    for frame in frames:
        decoder = PacketDecoder()
        decoder.feed(frame)
        out.append(protocol.decode_status(decoder.next_packet()))
        assert decoder.pending == 0
    return out


def write(device_id: int, name: str, value: int) -> bytes:
    reg = X_SERIES_TABLE[name]
    return protocol.write(device_id, reg.address, (value & ((1 << (8 * reg.size)) - 1)).to_bytes(reg.size, "little"))


@pytest.fixture
def chain():
    emulator = DynamixelChainEmulator(ids=[1, 2], clock=ManualClock())
    yield emulator
    emulator.close()


# --- the two crash sequences of the issue ----------------------------------------------------
# Both once killed the serving thread. The e-manual's servo refuses their values (data range
# error); the frame-level check of the same sequences is in test_dynamixel_fuzz.py.


@pytest.mark.parametrize("sequence", ["limits", "profile_velocity"])
def test_the_crash_sequences_are_refused_by_name_and_the_chain_serves_on(sequence):
    with DynamixelChainEmulator(ids=[1, 2]) as chain, DynamixelClient(chain.port, timeout_s=0.2) as client:
        names = ["max_position_limit", "min_position_limit"] if sequence == "limits" else ["profile_velocity"]
        for name in names:
            with pytest.raises(StatusError, match="range") as refused:
                client.write_register(1, name, 0xFFFFFFFF)
            assert name in str(refused.value)
        client.set_torque(1, True)
        for goal in (100, 4000, 2048):
            client.write_register(1, "goal_position", goal)
            client.read_register(1, "present_velocity")
        with pytest.raises(StatusError, match="limit"):  # past Max Position Limit: refused, not clamped
            client.write_register(1, "goal_position", 4096)
        assert client.ping(1).model_number == 1020 and client.ping(2).model_number == 1020
        assert chain._thread.is_alive() and chain.handler_faults == {}


# --- the chain's safety net -------------------------------------------------------------------


def test_a_frame_the_line_falls_silent_in_does_not_swallow_the_next_instruction():
    with DynamixelChainEmulator(ids=[1]) as chain, DynamixelClient(chain.port, timeout_s=0.2, retries=0) as client:
        line = os.open(chain.port, os.O_RDWR | os.O_NOCTTY)
        try:  # noise that looks like the start of a 1000-byte frame, then silence
            os.write(line, protocol.HEADER + bytes([1]) + struct.pack("<H", 1000) + b"\x03")
        finally:
            os.close(line)
        # The line falls silent: the emulator drops the frame it began (the event waited for),
        # and the next instruction is read as one of its own.
        assert wait_until(lambda: chain.dropped_frames > 0, changed=chain.changed)
        assert chain.dropped_frames == 1
        assert client.ping(1).model_number == 1020
        assert chain.dropped_frames == 1


def test_a_fault_of_the_emulator_is_counted_and_answered_with_result_fail(chain, monkeypatch):
    def broken(address: int, length: int) -> tuple[int, bytes]:
        raise IndexError("a bug in the emulator")

    monkeypatch.setattr(chain.servo(1), "read", broken)
    (reply,) = statuses(list(chain.feed(protocol.read(1, 132, 4))))
    assert reply.id == 1 and reply.error == 1  # result_fail
    assert chain.handler_faults == {"IndexError": 1} and isinstance(chain.last_handler_fault, IndexError)
    assert statuses(list(chain.feed(protocol.sync_read([1, 2], 132, 4)))) == []  # broadcast: no reply
    assert [s.id for s in statuses(list(chain.feed(protocol.ping(2))))] == [2]  # and it keeps serving


# --- hypothesis: extreme values, then goals; any bytes ----------------------------------------

WRITABLE = [r for r in X_SERIES_TABLE.registers.values() if r.access == "RW"]


def extremes(size: int) -> st.SearchStrategy[int]:
    bits = 8 * size
    return st.one_of(st.sampled_from([0, 1, (1 << bits) - 1, (1 << (bits - 1)) - 1, 1 << (bits - 1)]),
                     st.integers(0, (1 << bits) - 1))


@st.composite
def extreme_sequences(draw) -> list[tuple[str, object]]:
    steps: list[tuple[str, object]] = []
    for _ in range(draw(st.integers(1, 4))):
        reg = draw(st.sampled_from(WRITABLE))
        value = draw(extremes(reg.size)).to_bytes(reg.size, "little")
        device_id = draw(st.sampled_from([1, 2, protocol.BROADCAST_ID]))
        steps.append(("frame", protocol.write(device_id, reg.address, value)))
    steps.append(("frame", write(1, "torque_enable", 1)))
    for _ in range(draw(st.integers(1, 3))):
        steps.append(("frame", write(draw(st.sampled_from([1, 2])), "goal_position", draw(extremes(4)))))
        steps.append(("advance", draw(st.sampled_from([0.0, 1e-9, 1e-6, 1e-3, 1.0, 1000.0]))))
        steps.append(("frame", draw(st.sampled_from([protocol.read(1, 124, 24), protocol.sync_read([1, 2], 132, 4),
                                                     protocol.reboot(2), protocol.ping(protocol.BROADCAST_ID)]))))
    return steps


@FUZZ
@given(extreme_sequences())
def test_extreme_writes_then_goals_never_fault_the_chain(steps):
    clock = ManualClock()
    chain = DynamixelChainEmulator(ids=[1, 2], clock=clock)
    try:
        for kind, value in steps:
            if kind == "advance":
                clock.advance(value)
            else:
                statuses(list(chain.feed(value)))
        assert chain.handler_faults == {}
        assert {p.id for p in statuses(list(chain.feed(protocol.ping(protocol.BROADCAST_ID))))} == \
            {s.id for s in chain.servos}
    finally:
        chain.close()


def sealed(device_id: int, body: bytes) -> bytes:
    """A random body under a valid length and CRC, so the decoder's checks behind it run."""
    frame = protocol.HEADER + bytes([device_id]) + struct.pack("<H", len(body) + 2) + body
    return frame + struct.pack("<H", protocol.crc16(frame))


streams = st.one_of(
    st.binary(max_size=80),
    st.builds(sealed, st.sampled_from([1, 2, 0xFE, 0xFD, 0xFF, 7]), st.binary(min_size=1, max_size=40)),
    st.builds(lambda head, body: sealed(1, bytes([head]) + body),
              st.sampled_from(sorted(protocol.INSTRUCTION_NAMES)), st.binary(max_size=30)),
)


@FUZZ
@given(st.lists(st.tuples(streams, st.sampled_from([0.0, 1e-9, 0.01, 5.0])), min_size=1, max_size=6))
def test_any_bytes_leave_the_chain_answering(inputs):
    clock = ManualClock()
    chain = DynamixelChainEmulator(ids=[1, 2], clock=clock)
    try:
        for data, dt in inputs:
            clock.advance(dt)
            statuses(list(chain.feed(data)))
        assert chain.handler_faults == {}
        ids = {s.id for s in chain.servos}
        # The host waits for the line to go quiet before it pings: a frame left half received
        # (a header whose length promises more) would take the ping as its body otherwise, on
        # a real servo too.
        chain.line_quiet()
        assert {p.id for p in statuses(list(chain.feed(protocol.ping(protocol.BROADCAST_ID))))} == ids
    finally:
        chain.close()


@FUZZ
@given(streams)
def test_status_decoding_of_crc_valid_random_bodies_raises_only_typed_errors(data):
    decoder = PacketDecoder()
    decoder.feed(data)
    for _ in range(len(data) + 2):
        try:
            packet = decoder.next_packet()
            if packet is None:
                break
            protocol.decode_status(packet).raise_for_error()
        except DynamixelError:
            pass


# --- the file readers -------------------------------------------------------------------------


def test_an_integer_of_5000_digits_in_a_toml_file_is_a_config_error(tmp_path):
    from calibration import calfile
    from pointing.setup import config

    path = tmp_path / "pointing.toml"
    path.write_text("seed = " + "9" * 5000 + "\n")
    with pytest.raises(ConfigError, match="malformed TOML"):
        config.load(path)
    with pytest.raises(ConfigError, match="malformed TOML"):
        calfile.read(path)


TOML_VALUES = st.one_of(
    st.integers(), st.floats(), st.booleans(), st.text(max_size=20), st.just("9" * 5000),
    st.lists(st.floats(allow_nan=True), max_size=4), st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


@st.composite
def mutated_toml(draw, text: str) -> bytes:
    data = bytearray(text.encode())
    if draw(st.booleans()):
        lines = text.split("\n")
        i = draw(st.integers(0, len(lines) - 1))
        key = lines[i].split(" = ", 1)[0] if " = " in lines[i] else "x"
        value = draw(TOML_VALUES)
        literal = value if isinstance(value, str) and value.isdigit() else tomli_w.dumps({"v": value})[4:].strip()
        lines[i] = f"{key} = {literal}"
        return "\n".join(lines).encode()
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(data)))
        if draw(st.booleans()) and at < len(data):
            data[at] = draw(st.integers(0, 255))
        else:
            data[at:at] = draw(st.sampled_from([b"[", b"]", b"=", b'"', b"\n[x]\n", b"{", b"\xff", b"[[[[[[[[[["]))
    return bytes(data)


def _default_config_text() -> str:
    from pointing.setup import config

    return tomli_w.dumps(config.as_dict(config.load(None)))


def _calibration_text() -> str:
    from calibration import calfile
    from calibration.schema import Calibration, CoverCal, JointLimitsCal, RestCal

    cal = Calibration(created="2026-12-13T10:00:00+00:00", devices={"backend": "sim"},
                      limits=JointLimitsCal(j1_deg=(30.0, 110.0), j2_deg=(60.0, 180.0)),
                      rest=RestCal(pose_deg=(105.0, 70.0), hand_px=(300.0, 200.0), radius_px=20.0),
                      cover=CoverCal(threshold_px=9.0))
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "calibration.toml"
        calfile.write(path, cal)
        return path.read_text()


def _read_as_file(raw: bytes, name: str, read: Callable[[Path], object]) -> None:
    """`read` of a file `name` holding `raw`: what it reads, or a ConfigError; nothing else."""
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / name
        path.write_bytes(raw)
        try:
            read(path)
        except ConfigError:
            pass


@FUZZ
@given(mutated_toml(_default_config_text()), st.booleans())
def test_config_reader_raises_only_config_errors(raw, recorded):
    from pointing.setup import config

    _read_as_file(raw, "pointing.toml", lambda path: config.load(path, recorded=recorded))


@FUZZ
@given(mutated_toml(_calibration_text()), st.booleans())
def test_calibration_reader_raises_only_config_errors(raw, check_hash):
    from calibration import calfile

    _read_as_file(raw, "calibration.toml", lambda path: calfile.read(path, check_hash=check_hash))


@pytest.fixture(scope="module")
def old_checkpoint() -> dict[str, np.ndarray]:
    with tarfile.open(OLD_RUN) as tar:
        data = tar.extractfile("checkpoint.npz").read()
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def saved(path: Path, arrays: dict[str, np.ndarray]) -> Path:
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)
    return path


@pytest.mark.parametrize("dtype", [np.float16, np.longdouble, np.int32, np.uint8])
def test_a_map_in_another_number_type_is_read_or_refused_with_a_config_error(tmp_path, old_checkpoint, dtype):
    from pointing.run import checkpoint

    arrays = dict(old_checkpoint)
    arrays["map.mran.P"] = arrays["map.mran.P"].astype(dtype)
    try:  # float16 made numpy's linear algebra raise TypeError while the covariance was checked
        loaded = checkpoint.read(saved(tmp_path / "checkpoint.npz", arrays))
    except ConfigError as exc:
        assert exc.key.startswith("map.mran.P")
    else:
        assert loaded.map.mran.P.dtype == np.float64


def test_an_archive_of_an_unknown_zip_version_is_a_config_error(tmp_path, old_checkpoint):
    from pointing.run import checkpoint

    path = saved(tmp_path / "checkpoint.npz", old_checkpoint)
    data = bytearray(path.read_bytes())
    directory = data.index(b"PK\x01\x02")  # the first central directory entry
    data[directory + 6] = 201  # "version needed to extract" 20.1: zipfile raised NotImplementedError
    path.write_bytes(bytes(data))
    with pytest.raises(ConfigError, match="not a readable .npz"):
        checkpoint.read(path)


NPY_KINDS = [np.float16, np.float32, np.int8, np.uint64, np.bool_, np.complex128, "U3", "S3", object]


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_checkpoint_reader_raises_only_config_errors(tmp_path, old_checkpoint, data):
    from pointing.run import checkpoint

    arrays = dict(old_checkpoint)
    key = data.draw(st.sampled_from(sorted(arrays)))
    change = data.draw(st.sampled_from(["dtype", "shape", "meta", "remove", "bytes"]))
    if change == "dtype":
        try:
            arrays[key] = arrays[key].astype(data.draw(st.sampled_from(NPY_KINDS)))
        except (TypeError, ValueError):
            arrays[key] = np.array(0.5)
    elif change == "shape":
        arrays[key] = np.zeros(data.draw(st.sampled_from([(), (0,), (3,), (87, 86), (2, 2, 2)])))
    elif change == "meta":
        document = checkpoint_meta(arrays)
        field = data.draw(st.sampled_from(sorted(document)))
        document[field] = data.draw(st.one_of(st.none(), st.integers(), st.floats(), st.text(max_size=5),
                                              st.lists(st.integers(), max_size=3), st.just({"a": [1]})))
        arrays["meta"] = np.array(json.dumps(document))
    elif change == "remove":
        del arrays[key]
    path = saved(tmp_path / "checkpoint.npz", arrays)
    if change == "bytes":
        raw = bytearray(path.read_bytes())
        for _ in range(data.draw(st.integers(1, 4))):
            at = data.draw(st.integers(0, len(raw) - 1))
            raw[at] = data.draw(st.integers(0, 255))
        path.write_bytes(bytes(raw[:data.draw(st.integers(0, len(raw)))]))
    try:
        checkpoint.read(path)
    except ConfigError:
        pass
