"""Fuzz campaign: random and mutated inputs into every decoder that takes bytes from outside.

A script, not a test (the test suite keeps small hypothesis runs in
tests/firmware_iface/test_fuzz_typed_errors.py):

    .venv/bin/python benchmarks/fuzz_decoders.py [--n N] [--n-per NAME=N ...] [--only NAME,...]
                                                 [--seed S] [--save DIR] [--by-family]

Every decoder gets N inputs (default 100,000 each), generated from a seed so a run can be
repeated input for input. What may come out of a decoder is that layer's typed error; anything
else is a finding, reported with its type, how often it came, where it was raised (the innermost
frame of our code, and the raising frame when that lies in a library) and the first input that
raised it (hex, and with --save the whole input as a file, ready to be replayed). The exit code is
always 0: this is a measurement.

Decoders, their entry points and their typed errors:

  dxl.status          PacketDecoder (fed in random chunks) + decode_status + raise_for_error:
                      firmware_iface.dynamixel.errors.DynamixelError
  dxl.instruction     PacketDecoder over instruction streams, each packet re-encoded: DynamixelError
  dxl.emulator        the servo chain's byte entry point (`DynamixelChainEmulator.feed`, what its
                      serving thread calls with the bytes read from the pty) on one 6-servo chain for
                      all inputs, the clock moving between them. Nothing may escape, and a fault the
                      chain's own safety net catches (`handler_faults`) is still a finding; every
                      reply must decode as a status packet. Typed: a mangled frame dropped, or a
                      status packet with an error number. Then the serving thread takes more fuzz
                      through the real pty, and a DynamixelClient must still find every servo and
                      read it correctly. Every instruction of the e-manual comes: ping, read,
                      write, reg write and action, factory reset, reboot, clear, sync, bulk, fast
                      sync and fast bulk reads, sync and bulk writes, and unknown ones.
  dxl.sequences       well-formed writes of extreme values (limits, velocities, gains, ids...)
                      followed by torque, goals, clock steps from 1 ns to 1000 s and reads, each
                      sequence on a fresh 2-servo chain through the same entry point
  cia402.emulator     `Cia402Emulator.on_frame(can_id, data)` (documented never to raise), bursts of
                      1-6 frames with the manual clock ticked between bursts. Typed: `frame_errors`
                      counted. An exception canopen's SDO server swallows (it logs it and answers
                      with a general abort) is a finding too; so is one from a tick. Afterwards the
                      emulator must answer an NMT reset and SDO uploads on the bus.
  cia402.client.frames  the client's received-frame path (`client.network.notify`, what the notifier
                      thread calls) on a client brought up against emulated drives: TPDOs, EMCY,
                      heartbeats, stray SDO responses, NMT, any id; then `check()`, `read()` and
                      `state()`. Typed: firmware_iface.cia402.errors.Cia402Error. Afterwards a
                      joint must still move where it is told.
  cia402.client.sdo   SDO responses scripted per request (expedited, segmented, abort, download
                      acknowledge, mutated, wrong length, wrong node) answering `identity()`,
                      `state()`, `read()` and SDO writes: Cia402Error
  config              pointing.setup.config.load(path[, recorded=True]): hal.config_schema.ConfigError
  calibration         calibration.calfile.read(path[, check_hash=False]): ConfigError
  checkpoint          pointing.run.checkpoint.read(path[, expected_config_hash]): ConfigError

Inputs: purely random bytes and frames, and mutations of valid ones: bit flips, byte changes,
truncation, extension, insertion and deletion, duplicated slices, interesting values; a valid
header with a random body; a random body under a valid length and CRC (otherwise the CRC check
hides everything behind it); a mutated frame whose length and CRC are fixed afterwards; a valid
frame whose parameters are replaced by random ones of the same length. The file readers get
mutations of valid files (from the defaults, every backend's section, the recorded config of a
previous build, a calibration with every section, the previous build's checkpoint and this
build's): byte flips in the TOML, values replaced by values of other types, keys removed or
added, tables turned into values, deep nesting, huge arrays, long strings, over-size files; for
the checkpoint also truncated and damaged archives, .npy headers rewritten inside a sound zip,
arrays of other dtypes and shapes, keys added, removed and renamed, and the JSON document inside
changed (values of other types, huge numbers, NaN, deep nesting, odd unicode, text mutations),
always with a correct zip structure. Files are written to /dev/shm (tmpfs) when it exists.

Throughput is that of the whole loop (making the input, writing a file, decoding), with the
share spent in the decoder alone given beside it; the slowest single input is reported too.
"serving after" is the check that the emulator or client still works once its fuzz is over.
"""

from __future__ import annotations

import argparse
import copy
import io
import json
import logging
import math
import os
import random
import re
import shutil
import struct
import sys
import tarfile
import tempfile
import threading
import time
import traceback
import uuid
import warnings
import zipfile
import zlib
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench_result import Result, Row, add_json_option, write  # noqa: E402

from firmware_iface.dynamixel import protocol  # noqa: E402
from firmware_iface.dynamixel.control_table import X_SERIES_TABLE  # noqa: E402
from firmware_iface.dynamixel.emulator import DynamixelChainEmulator  # noqa: E402
from firmware_iface.dynamixel.errors import DynamixelError  # noqa: E402
from firmware_iface.dynamixel.protocol import HEADER, Packet, PacketDecoder  # noqa: E402
from hal.clock import ManualClock as DxlClock  # noqa: E402
from hal.config_schema import ConfigError  # noqa: E402

DEFAULT_N = 100_000
OLD_RUN = ROOT / "tests" / "pointing" / "data" / "old-build-6d007b5-run.tar.gz"


# --- findings and the campaign loop -----------------------------------------------------------


class Hidden(Exception):
    """An exception that did not escape the decoder (a safety net or a library caught it), but
    was raised inside it all the same: still a finding."""

    def __init__(self, original: BaseException, how: str) -> None:
        super().__init__(f"{type(original).__name__}: {original} ({how})")
        self.original, self.how = original, how


class Hang(Exception):
    """The decoder stopped consuming its input."""


class BadReply(Exception):
    """An emulator sent something that is not a valid status packet, or a wrong answer."""


@dataclass
class Input:
    """One input: what the decoder gets, how it was made, and its bytes for the report."""

    payload: Any
    family: str
    raw: bytes = b""
    detail: str = ""  # the mutation in full, when `family` only names its kind


def coarse(how: str) -> str:
    """The kind of a mutation, for counting: its first step, without the field it hit."""
    first = how.split(", ")[0]
    return re.sub(r"\b(?:map|meta)(?:\.\w+)+(?:\.npy)?", "X", first)


@dataclass
class Finding:
    type: str
    where: str
    count: int = 0
    family: str = ""
    example: bytes = b""
    message: str = ""
    trace: str = ""
    saved: str = ""


@dataclass
class Tally:
    name: str
    inputs: int = 0
    seconds: float = 0.0
    decoder_seconds: float = 0.0
    slowest_s: float = 0.0
    typed: int = 0
    accepted: int = 0
    findings: dict[tuple[str, str], Finding] = field(default_factory=dict)
    misplaced: dict[tuple[str, str], Finding] = field(default_factory=dict)  # typed, caught in the wrong place
    families: Counter[tuple[str, str]] = field(default_factory=Counter)
    notes: list[str] = field(default_factory=list)
    check: str = "-"  # the serving check after the fuzz, where there is one: "ok" or "FAILED"

    @property
    def untyped(self) -> int:
        return sum(f.count for f in self.findings.values())


def _frame_text(frame: traceback.FrameSummary) -> str:
    path = Path(frame.filename)
    try:
        shown = str(path.resolve().relative_to(ROOT))
    except ValueError:
        shown = path.name
    if "site-packages" in frame.filename:
        shown = frame.filename.split("site-packages/", 1)[1]
    elif "/lib/python3" in frame.filename:
        shown = "stdlib " + path.name
    return f"{shown}:{frame.lineno} {frame.name}"


def _ours(frame: traceback.FrameSummary) -> bool:
    name = frame.filename
    return name.startswith(str(ROOT)) and "/.venv/" not in name and not name.endswith("fuzz_decoders.py")


def location(exc: BaseException) -> str:
    """The innermost frame of our code, and the raising frame when that lies elsewhere."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return "(no traceback)"
    ours = [f for f in frames if _ours(f)][-2:]  # the caller too: one encode serves many registers
    inner = frames[-1]
    text = " > ".join(_frame_text(f) for f in ours)
    if ours and ours[-1] is inner:
        return text
    if ours:
        return f"{text} -> {_frame_text(inner)}"
    return _frame_text(inner)


def short_hex(data: bytes, limit: int = 48) -> str:
    text = data[:limit].hex(" ")
    return text if len(data) <= limit else f"{text} ... ({len(data)} bytes)"


class Decoder:
    """One decoder under fuzz. `generate` makes an input from `rng`; `run` feeds it and returns
    "typed" or "accepted", or raises (a typed error counts as "typed", anything else, and a
    `Hidden`, is a finding)."""

    name = ""
    typed: tuple[type[BaseException], ...] = ()
    inner_typed: tuple[type[BaseException], ...] = ()  # typed errors, when a `Hidden` carries one

    def setup(self, work: Path) -> None:
        self.work = work

    def generate(self, rng: random.Random, i: int) -> Input:
        raise NotImplementedError

    def run(self, item: Input) -> str:
        raise NotImplementedError

    def teardown(self, tally: Tally, rng: random.Random) -> None:
        pass


def record(tally: Tally, exc: BaseException, item: Input, save: Path | None, misplaced: bool = False) -> None:
    original, how = (exc.original, exc.how) if isinstance(exc, Hidden) else (exc, "")
    kind = type(original).__name__ + (f" [{how}]" if how else "")
    where = location(original)
    key = (kind, where)
    found = tally.misplaced if misplaced else tally.findings
    finding = found.get(key)
    if finding is None:
        finding = Finding(kind, where, family=item.detail or item.family, example=item.raw,
                          message=" ".join(str(original).split())[:200],
                          trace="".join(traceback.format_exception(original)[-8:]))
        found[key] = finding
        if save is not None:
            path = save / f"{tally.name}-{'misplaced-' if misplaced else ''}{len(found)}.bin"
            path.write_bytes(item.raw)
            finding.saved = str(path)
    finding.count += 1


def campaign(decoder: Decoder, n: int, seed: int, work: Path, save: Path | None) -> Tally:
    tally = Tally(decoder.name)
    rng = random.Random(seed * 1_000_003 + zlib.crc32(decoder.name.encode()))
    decoder.setup(work)
    start = time.perf_counter()
    for i in range(n):
        item = decoder.generate(rng, i)
        t0 = time.perf_counter()
        outcome = "untyped"
        try:
            outcome = decoder.run(item)
        except decoder.typed:
            outcome = "typed"
        except Hidden as exc:
            if isinstance(exc.original, decoder.inner_typed):
                outcome = "typed"  # a typed error, but caught where it should not have gone
                record(tally, exc, item, save, misplaced=True)
            else:
                record(tally, exc, item, save)
        except Exception as exc:  # noqa: BLE001 - that is what is being counted
            record(tally, exc, item, save)
        spent = time.perf_counter() - t0
        tally.decoder_seconds += spent
        tally.slowest_s = max(tally.slowest_s, spent)
        if outcome == "typed":
            tally.typed += 1
        elif outcome == "accepted":
            tally.accepted += 1
        tally.families[(item.family, outcome)] += 1
        tally.inputs += 1
    tally.seconds = time.perf_counter() - start
    try:
        decoder.teardown(tally, rng)
    except Exception as exc:  # noqa: BLE001
        tally.notes.append(f"serving: the check after the fuzz FAILED: {type(exc).__name__}: {exc}")
        if not isinstance(exc, (*decoder.typed, *decoder.inner_typed)):
            record(tally, exc, Input(None, "the check after the fuzz"), save)
    checks = [note for note in tally.notes if note.startswith("serving:")]
    tally.check = "-" if not checks else "ok" if all(n.startswith("serving: OK") for n in checks) else "FAILED"
    return tally


# --- byte mutation ----------------------------------------------------------------------------

INTERESTING8 = (0x00, 0x01, 0x02, 0x7F, 0x80, 0xFD, 0xFE, 0xFF)
INTERESTING32 = (0, 1, 0x7F, 0x80, 0xFF, 0x7FFF, 0x8000, 0xFFFF, 0x10000, 0x7FFFFFFF, 0x80000000, 0xFFFFFFFF)


def mutate_bytes(rng: random.Random, data: bytes, rounds: int | None = None,
                 tokens: tuple[bytes, ...] = (), start: int = 0) -> bytes:
    """`data` with a few random edits at or after `start`."""
    buf = bytearray(data)
    for _ in range(rounds if rounds is not None else rng.choice((1, 1, 1, 2, 2, 3, 4, 8))):
        n = len(buf)
        lo = min(start, n)
        at = rng.randint(lo, n)
        op = rng.randrange(13 if tokens else 12)
        if op == 0 and at < n:
            buf[at] ^= 1 << rng.randrange(8)
        elif op == 1 and at < n:
            buf[at] = rng.randrange(256)
        elif op == 2 and at < n:
            buf[at] = rng.choice(INTERESTING8)
        elif op == 3:
            del buf[at:at + rng.randint(1, 8)]
        elif op == 4:
            buf[at:at] = rng.randbytes(rng.randint(1, 8))
        elif op == 5:
            del buf[at:]
        elif op == 6:
            buf += rng.randbytes(rng.randint(1, 32))
        elif op == 7 and n > lo:
            a = rng.randint(lo, n - 1)
            piece = buf[a:a + rng.randint(1, 16)]
            buf[at:at] = piece
        elif op == 8 and at + 2 <= n:
            size = 4 if at + 4 <= n and rng.random() < 0.5 else 2
            value = rng.choice(INTERESTING32) & ((1 << (8 * size)) - 1)
            buf[at:at + size] = value.to_bytes(size, "little")
        elif op == 9 and n - lo >= 2:
            a, b = rng.randint(lo, n - 1), rng.randint(lo, n - 1)
            buf[a], buf[b] = buf[b], buf[a]
        elif op == 10:
            buf[at:at + rng.randint(1, 8)] = bytes(rng.randint(1, 8))
        elif op == 11 and at < n:
            buf[at] = (buf[at] + rng.choice((-1, 1))) & 0xFF
        elif op == 12:
            buf[at:at] = rng.choice(tokens)
    return bytes(buf)


def cut_points(rng: random.Random, length: int) -> list[int]:
    return sorted(rng.randint(0, length) for _ in range(rng.choice((0, 0, 1, 2, 5))))


def chunks(data: bytes, cuts: list[int]) -> list[bytes]:
    edges = sorted({0, len(data), *(min(c, len(data)) for c in cuts)})
    return [data[a:b] for a, b in zip(edges, edges[1:])] or [b""]


# --- Dynamixel --------------------------------------------------------------------------------

DXL_TOKENS = (HEADER, b"\xff\xff\xfd\xfd", b"\xff\xff\xfd", b"\xfd")
DXL_REGISTERS = tuple(X_SERIES_TABLE.registers.values())
DXL_WRITABLE = tuple(r for r in DXL_REGISTERS if r.access == "RW")


def extreme(rng: random.Random, size: int) -> int:
    """An unsigned value of `size` bytes: a bound, a sign edge, or random."""
    bits = 8 * size
    return rng.choice((0, 1, (1 << bits) - 1, (1 << (bits - 1)) - 1, 1 << (bits - 1),
                       (1 << bits) - 2, rng.getrandbits(bits), rng.randint(0, 4095))) & ((1 << bits) - 1)


def dxl_id(rng: random.Random, ids: list[int], broadcast: bool = True) -> int:
    r = rng.random()
    if r < 0.7 and ids:
        return rng.choice(ids)
    if r < 0.8 and broadcast:
        return protocol.BROADCAST_ID
    return rng.randint(0, protocol.MAX_ID)


def dxl_address(rng: random.Random) -> tuple[int, int]:
    """(address, length) mostly of real registers, sometimes anywhere."""
    r = rng.random()
    if r < 0.6:
        reg = rng.choice(DXL_REGISTERS)
        return reg.address, reg.size
    if r < 0.8:
        a = rng.choice(DXL_REGISTERS).address
        return a, rng.randint(1, 150)
    return rng.choice((0, rng.randint(0, 200), 0xFFFF, 147, 146)), rng.choice((0, 1, 4, rng.randint(0, 300), 0xFFFF))


def instruction_frame(rng: random.Random, ids: list[int]) -> bytes:
    kind = rng.randrange(11)
    if kind == 0:
        return protocol.ping(dxl_id(rng, ids))
    if kind == 1:
        return protocol.read(dxl_id(rng, ids, broadcast=False), *dxl_address(rng))
    if kind in (2, 3):
        if kind == 2:
            reg = rng.choice(DXL_WRITABLE)
            address, data = reg.address, extreme(rng, reg.size).to_bytes(reg.size, "little")
        else:
            address, length = dxl_address(rng)
            data = rng.randbytes(min(length, 60) or rng.randint(0, 4))
        return protocol.write(dxl_id(rng, ids), address, data)
    if kind == 4:
        return protocol.reboot(dxl_id(rng, ids))
    if kind == 5:
        chosen = [dxl_id(rng, ids, broadcast=False) for _ in range(rng.randint(0, 8))]
        return protocol.sync_read(chosen, *dxl_address(rng))
    if kind == 6:
        address, length = dxl_address(rng)
        length = min(length, 16)
        chosen = {dxl_id(rng, ids, broadcast=False): rng.randbytes(length) for _ in range(rng.randint(0, 6))}
        return protocol.sync_write(address, length, chosen)
    if kind == 7:  # the torque switch and a goal: what moves a joint
        servo = dxl_id(rng, ids)
        if rng.random() < 0.5:
            return protocol.write(servo, 64, bytes([rng.choice((0, 1, 1, 2, 255))]))
        return protocol.write(servo, 116, extreme(rng, 4).to_bytes(4, "little"))
    if kind == 8:  # the group reads and writes beyond sync: bulk, fast sync, fast bulk
        chosen = [dxl_id(rng, ids, broadcast=False) for _ in range(rng.randint(0, 6))]
        r = rng.random()
        if r < 0.3:
            return protocol.sync_read(chosen, *dxl_address(rng), fast=True)
        if r < 0.7:
            return protocol.bulk_read([(i, *dxl_address(rng)) for i in chosen], fast=rng.random() < 0.5)
        return protocol.bulk_write([(i, rng.choice(DXL_WRITABLE).address, rng.randbytes(rng.choice((1, 2, 4))))
                                    for i in chosen])
    if kind == 9:  # reg write and action, factory reset, clear
        servo, r = dxl_id(rng, ids), rng.random()
        if r < 0.35:
            reg = rng.choice(DXL_WRITABLE)
            return protocol.reg_write(servo, reg.address, extreme(rng, reg.size).to_bytes(reg.size, "little"))
        if r < 0.6:
            return protocol.action(servo)
        if r < 0.8:
            return protocol.factory_reset(servo, rng.choice((0xFF, 0x01, 0x02, rng.randrange(256))))
        return protocol.clear_multi_turn(servo)
    instruction = rng.choice((*protocol.INSTRUCTION_NAMES, rng.randrange(256)))
    return protocol.encode_packet(dxl_id(rng, ids), instruction, rng.randbytes(rng.randint(0, 40)))


def status_frame(rng: random.Random, ids: list[int]) -> bytes:
    device = rng.choice(ids) if rng.random() < 0.8 else rng.randint(0, protocol.MAX_ID)
    error = rng.choice((0, 0, 0, 0x80, rng.randint(1, 7), rng.randrange(256)))
    r = rng.random()
    if r < 0.3:
        params = struct.pack("<HB", 1020, 48)
    elif r < 0.7:
        params = rng.randbytes(rng.choice((1, 2, 4, 4, 8, 24)))
    else:
        params = rng.randbytes(rng.randint(0, 60))
    return protocol.status(device, error, params)


def sealed_frame(device: int, body: bytes, length: int | None = None) -> bytes:
    """A frame with a valid CRC around `body` (instruction byte first), length fixed unless given."""
    frame = HEADER + bytes([device]) + struct.pack("<H", len(body) + 2 if length is None else length) + body
    return frame + struct.pack("<H", protocol.crc16(frame))


def random_body(rng: random.Random, instruction: int | None) -> bytes:
    body = bytearray(rng.randbytes(rng.choice((0, 1, 2, 4, 5, 8, rng.randint(0, 80)))))
    for _ in range(rng.choice((0, 0, 1, 3))):  # stuffing sequences in odd places
        at = rng.randint(0, len(body))
        body[at:at] = rng.choice((b"\xff\xff\xfd", b"\xff\xff\xfd\xfd", b"\xff\xff", b"\xfd"))
    first = rng.randrange(256) if instruction is None else instruction
    return bytes([first]) + bytes(body)


def dxl_stream(rng: random.Random, valid: Callable[[], bytes], instructions: tuple[int, ...],
               ids: list[int]) -> tuple[bytes, str]:
    """One input for a Dynamixel decoder, and the family it belongs to."""
    family = rng.randrange(9)
    if family == 0:
        return rng.randbytes(rng.randint(0, 80)), "random bytes"
    if family == 1:
        data = bytearray(rng.randbytes(rng.randint(0, 60)))
        for _ in range(rng.randint(1, 3)):
            at = rng.randint(0, len(data))
            data[at:at] = HEADER
        return bytes(data), "random bytes with headers"
    if family == 2:
        data = b"".join(valid() for _ in range(rng.randint(1, 3)))
        return mutate_bytes(rng, data, tokens=DXL_TOKENS), "mutated valid frames"
    if family == 3:
        device = rng.choice(ids) if rng.random() < 0.8 else rng.randrange(256)
        length = rng.choice((0, 1, 2, 3, 4, 5, 7, 12, 1024, 1025, 0xFFFF, rng.randint(0, 120)))
        tail = rng.randbytes(rng.randint(0, 90))
        return HEADER + bytes([device]) + struct.pack("<H", length) + tail, "valid header, random body"
    if family == 4:
        device = rng.choice(ids) if rng.random() < 0.75 else rng.choice((0xFD, 0xFF, 0xFE, rng.randrange(256)))
        instruction = rng.choice((*instructions, None))
        return sealed_frame(device, random_body(rng, instruction)), "random body under a valid CRC"
    if family == 5:
        frame = valid()
        body = mutate_bytes(rng, frame[7:-2], tokens=DXL_TOKENS)
        length = None if rng.random() < 0.8 else rng.randint(0, 200)
        return sealed_frame(frame[4], body or bytes([rng.randrange(256)]), length), "mutated, length and CRC fixed"
    if family == 6:
        frame = valid()
        body = frame[7:8] + rng.randbytes(len(frame) - 10)
        return sealed_frame(frame[4], body), "sane length, random content, valid CRC"
    if family == 7:
        frames = [valid() for _ in range(rng.randint(1, 4))]
        noise = [rng.randbytes(rng.choice((0, 0, 1, 5))) for _ in frames]
        return b"".join(n + f for n, f in zip(noise, frames)), "valid frames with noise between"
    return valid(), "valid frame"


def pull(decoder: PacketDecoder, chunk: bytes, on_packet: Callable[[Packet], None]) -> bool:
    """Feed one chunk and take every packet; True when a typed error came up. Bounded: every
    call of next_packet must return a packet or consume bytes."""
    decoder.feed(chunk)
    typed = False
    for _ in range(len(chunk) + decoder.pending + 2):
        try:
            packet = decoder.next_packet()
        except DynamixelError:
            typed = True
            continue
        if packet is None:
            return typed
        try:
            on_packet(packet)
        except DynamixelError:
            typed = True
    raise Hang(f"the decoder still holds {decoder.pending} bytes after {len(chunk) + 2} calls")


class DxlStatus(Decoder):
    name = "dxl.status"
    typed = (DynamixelError,)
    IDS = (1, 2, 3, 4, 5, 6)

    def generate(self, rng: random.Random, i: int) -> Input:
        data, family = dxl_stream(rng, lambda: status_frame(rng, list(self.IDS)), (protocol.STATUS,), list(self.IDS))
        return Input((data, cut_points(rng, len(data))), family, data)

    def run(self, item: Input) -> str:
        data, cuts = item.payload
        decoder = PacketDecoder()
        typed = False

        def status(packet: Packet) -> None:
            reply = protocol.decode_status(packet)
            _ = (reply.alert, reply.error_number, bytes(reply.params))
            reply.raise_for_error()

        for chunk in chunks(data, cuts):
            typed |= pull(decoder, chunk, status)
        return "typed" if typed else "accepted"


class DxlInstruction(Decoder):
    name = "dxl.instruction"
    typed = (DynamixelError,)
    IDS = (1, 2, 3, 4, 5, 6)

    def generate(self, rng: random.Random, i: int) -> Input:
        data, family = dxl_stream(rng, lambda: instruction_frame(rng, list(self.IDS)),
                                  tuple(protocol.INSTRUCTION_NAMES), list(self.IDS))
        return Input((data, cut_points(rng, len(data))), family, data)

    def run(self, item: Input) -> str:
        data, cuts = item.payload
        decoder = PacketDecoder()
        typed = False
        for chunk in chunks(data, cuts):
            typed |= pull(decoder, chunk, lambda packet: packet.encode())
        return "typed" if typed else "accepted"


def check_replies(frames: list[bytes]) -> bool:
    """Every frame the chain sent must be one status packet; True when one reports an error."""
    error = False
    for frame in frames:
        decoder = PacketDecoder()
        decoder.feed(frame)
        try:
            packet = decoder.next_packet()
            reply = protocol.decode_status(packet) if packet is not None else None
        except DynamixelError as exc:
            raise BadReply(f"the chain sent {frame.hex(' ')}: {exc}") from None
        if reply is None or decoder.pending:
            raise BadReply(f"the chain sent {frame.hex(' ')}, not one status packet")
        error |= reply.error_number != 0
    return error


class ChainFeeder:
    """Bytes into a chain as its serving thread hands them over; the chain's safety net, when
    it has one, is watched for faults it caught."""

    def __init__(self, chain: DynamixelChainEmulator) -> None:
        self.chain = chain
        self.has_feed = hasattr(chain, "feed")

    def _faults(self) -> int:
        return sum(getattr(self.chain, "handler_faults", Counter()).values())

    def _dropped(self) -> int:
        return getattr(self.chain, "dropped_frames", 0)

    def feed(self, data: bytes) -> tuple[list[bytes], bool]:
        """(frames sent back, whether a mangled frame was dropped)."""
        faults, dropped = self._faults(), self._dropped()
        if self.has_feed:
            frames = list(self.chain.feed(data))
            mangled = self._dropped() > dropped
        else:  # a build before `feed`: the serving loop's own steps
            decoder, frames, mangled = self.chain._decoder, [], False
            decoder.feed(data)
            while True:
                try:
                    packet = decoder.next_packet()
                except DynamixelError:
                    mangled = True
                    continue
                if packet is None:
                    break
                frames += self.chain.handle(packet)
        if self._faults() > faults:
            fault = self.chain.last_handler_fault
            raise Hidden(fault, "caught by the chain's safety net")
        return frames, mangled


class DxlEmulator(Decoder):
    name = "dxl.emulator"
    typed = ()  # nothing may escape the chain
    inner_typed = (DynamixelError,)
    PTY_INPUTS = 2000

    def setup(self, work: Path) -> None:
        super().setup(work)
        self.clock = DxlClock()
        self.chain = DynamixelChainEmulator(ids=range(1, 7), clock=self.clock)
        self.feeder = ChainFeeder(self.chain)

    def ids(self) -> list[int]:
        return sorted({s.id for s in self.chain.servos})

    def generate(self, rng: random.Random, i: int) -> Input:
        ids = self.ids()
        data, family = dxl_stream(rng, lambda: instruction_frame(rng, ids), tuple(protocol.INSTRUCTION_NAMES), ids)
        dt = rng.choice((0.0, 0.0, 1e-9, 1e-6, 1e-3, 0.02, 0.5, 3.0))
        return Input((data, cut_points(rng, len(data)), dt), family, data)

    def run(self, item: Input) -> str:
        data, cuts, dt = item.payload
        self.clock.advance(dt)
        typed = False
        for chunk in chunks(data, cuts):
            frames, mangled = self.feeder.feed(chunk)
            typed |= mangled | check_replies(frames)
        return "typed" if typed else "accepted"

    def teardown(self, tally: Tally, rng: random.Random) -> None:
        tally.notes.append(serve_and_check(self.chain, rng, self.PTY_INPUTS, self.clock))


def serve_and_check(chain: DynamixelChainEmulator, rng: random.Random, inputs: int, clock: DxlClock) -> str:
    """More fuzz through the real pty with the serving thread running, then a client must find
    every servo, and read what the servo holds."""
    from firmware_iface.dynamixel.client import DynamixelClient
    from firmware_iface.dynamixel.errors import ResponseTimeout

    died: list[BaseException] = []
    previous_hook = threading.excepthook

    def hook(args: threading.ExceptHookArgs) -> None:
        died.append(args.exc_value)

    threading.excepthook = hook
    chain.start()
    try:
        fd = os.open(chain.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            for _ in range(inputs):
                ids = sorted({s.id for s in chain.servos})
                data, _ = dxl_stream(rng, lambda ids=ids: instruction_frame(rng, ids),
                                     tuple(protocol.INSTRUCTION_NAMES), ids)
                try:
                    os.write(fd, data)
                except BlockingIOError:
                    pass
                clock.advance(rng.choice((0.0, 1e-3, 0.1)))
                if rng.random() < 0.05:
                    time.sleep(0.002)
                    try:
                        os.read(fd, 65536)  # replies nobody waits for
                    except BlockingIOError:
                        pass
            before = chain.handled
            time.sleep(0.3)
            while chain.handled != before:  # until the thread has caught up
                before = chain.handled
                time.sleep(0.1)
        finally:
            os.close(fd)
        alive = chain._thread is not None and chain._thread.is_alive()
        if not alive:
            cause = f"{type(died[0]).__name__}: {died[0]}" if died else "no exception seen"
            return f"serving: the thread DIED during {inputs} fuzz inputs through the pty ({cause})"
        faults = sum(getattr(chain, "handler_faults", Counter()).values())
        with DynamixelClient(chain.port, timeout_s=0.2, retries=2) as client:
            found = client.broadcast_ping()
            with chain.lock:
                held_ids = Counter(s.id for s in chain.servos)
            expected = sorted(held_ids)
            if sorted(found) != expected:
                return f"serving: broadcast ping found ids {sorted(found)}, the chain has {expected}"
            # Servos the fuzz gave the same id all answer, one after the other, so a late twin's
            # reply could be taken for the next request's: those are only pinged (above).
            unique = [i for i in expected if held_ids[i] == 1]
            for device_id in unique:
                try:
                    client.reboot(device_id)  # RAM back to defaults (status return level included)
                except (ResponseTimeout, DynamixelError):
                    pass  # a status return level below 2 answers no reboot; it rebooted all the same
                ping = client.ping(device_id)
                model = X_SERIES_TABLE["model_number"].decode(client.read(device_id, 0, 2, allow_alert=True))
                position = X_SERIES_TABLE["present_position"].decode(client.read(device_id, 132, 4, allow_alert=True))
                with chain.lock:
                    held = [(s.get("model_number"), s.get("present_position")) for s in chain.servos
                            if s.id == device_id]
                if ping.model_number != 1020 or (model, position) not in held:
                    return f"serving: id {device_id} answered model {model} position {position}, holds {held}"
        shared = [i for i in expected if held_ids[i] > 1]
        return (f"serving: OK, the thread took {inputs} more fuzz inputs through the pty "
                f"({faults} handler faults counted in all); a client then found ids {expected} by "
                f"broadcast ping, and ids {unique} (the rest, {shared}, each held by several servos after "
                f"id writes) each answered reboot, ping and reads with what the servo holds")
    finally:
        threading.excepthook = previous_hook
        chain.close()


SEQUENCE_ADVANCES = (0.0, 1e-9, 1e-8, 1e-7, 1e-6, 1e-4, 0.005, 0.02, 1.0, 1000.0)


def sequence_steps(rng: random.Random, i: int) -> list[tuple[str, Any]]:
    """Well-formed writes of extreme values, then torque, goals, clock steps and reads."""
    ids = [1, 2]
    if i == 0:  # known: limit registers at 0xFFFFFFFF, then a goal
        return [("frame", protocol.write(1, 48, b"\xff\xff\xff\xff")),
                ("frame", protocol.write(1, 52, b"\xff\xff\xff\xff")),
                ("frame", protocol.write(1, 116, struct.pack("<i", 100)))]
    if i == 1:  # known: a huge profile velocity, then a goal
        return [("frame", protocol.write(1, 112, b"\xff\xff\xff\xff")),
                ("frame", protocol.write(1, 64, b"\x01")),
                ("frame", protocol.write(1, 116, struct.pack("<i", 4000))),
                ("advance", 1e-9), ("frame", protocol.read(1, 128, 8))]
    steps: list[tuple[str, Any]] = []
    for _ in range(rng.randint(1, 5)):
        reg = rng.choice(DXL_WRITABLE)
        value = extreme(rng, reg.size).to_bytes(reg.size, "little")
        device = rng.choice((*ids, protocol.BROADCAST_ID))
        if rng.random() < 0.2:
            steps.append(("frame", protocol.sync_write(reg.address, reg.size, {d: value for d in ids})))
        elif rng.random() < 0.1:  # one write over several registers
            span = rng.randint(reg.size, 40)
            data = bytes(rng.choice((0, 255)) for _ in range(span))
            steps.append(("frame", protocol.write(device, reg.address, data)))
        else:
            steps.append(("frame", protocol.write(device, reg.address, value)))
    if rng.random() < 0.8:
        steps.append(("frame", protocol.write(rng.choice((*ids, protocol.BROADCAST_ID)), 64, b"\x01")))
    for _ in range(rng.randint(1, 4)):
        goal = extreme(rng, 4) if rng.random() < 0.6 else rng.randint(0, 4095)
        if rng.random() < 0.3:
            steps.append(("frame", protocol.sync_write(116, 4, {d: goal.to_bytes(4, "little") for d in ids})))
        else:
            steps.append(("frame", protocol.write(rng.choice(ids), 116, goal.to_bytes(4, "little"))))
        for _ in range(rng.randint(1, 3)):
            steps.append(("advance", rng.choice(SEQUENCE_ADVANCES)))
            r = rng.random()
            if r < 0.4:
                steps.append(("frame", protocol.read(rng.choice(ids), 124, 24)))
            elif r < 0.7:
                steps.append(("frame", protocol.sync_read(ids, 132, 4)))
            elif r < 0.8:
                steps.append(("frame", protocol.reboot(rng.choice(ids))))
            elif r < 0.85:
                steps.append(("hardware_error", rng.choice(ids)))
            else:
                steps.append(("frame", protocol.ping(protocol.BROADCAST_ID)))
    return steps


class DxlSequences(Decoder):
    name = "dxl.sequences"
    typed = ()
    inner_typed = (DynamixelError,)

    def generate(self, rng: random.Random, i: int) -> Input:
        steps = sequence_steps(rng, i)
        raw = b"".join(s[1] if s[0] == "frame" else b"" for s in steps)
        return Input(steps, "known crash sequence" if i < 2 else "extreme writes, then goals", raw)

    def run(self, item: Input) -> str:
        clock = DxlClock()
        chain = DynamixelChainEmulator(ids=(1, 2), clock=clock)
        try:
            feeder = ChainFeeder(chain)
            typed = False
            for kind, value in item.payload:
                if kind == "advance":
                    clock.advance(value)
                elif kind == "hardware_error":
                    if any(s.id == value for s in chain.servos):  # an id write may have renamed it
                        chain.inject_hardware_error(value)
                else:
                    frames, mangled = feeder.feed(value)
                    typed |= mangled | check_replies(frames)
            return "typed" if typed else "accepted"
        finally:
            chain.close()


# --- CiA 402 ----------------------------------------------------------------------------------


def _cia402() -> Any:
    """The CiA 402 modules, imported when a CiA 402 decoder runs (python-can, canopen)."""
    import can

    from firmware_iface.cia402 import Cia402Client, Cia402Emulator, JointScaling, codec, default_joints, od
    from firmware_iface.cia402.errors import Cia402Error
    from hal.clock import ManualClock

    return can, Cia402Client, Cia402Emulator, JointScaling, ManualClock, codec, default_joints, od, Cia402Error


class SwallowedExceptions(logging.Handler):
    """Records the exceptions a library logs instead of raising (canopen's SDO server does)."""

    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.caught: list[BaseException] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.exc_info and record.exc_info[1] is not None:
            self.caught.append(record.exc_info[1])

    def __enter__(self) -> SwallowedExceptions:
        self.logger = logging.getLogger("canopen")
        self.propagate = self.logger.propagate
        self.logger.addHandler(self)
        self.logger.propagate = False  # counted here, not printed 100,000 times
        return self

    def __exit__(self, *exc: object) -> None:
        self.logger.removeHandler(self)
        self.logger.propagate = self.propagate


def od_entries() -> list[tuple[int, int, int, bool]]:
    """(index, subindex, size in bytes, signed) of every variable of the emulated drive."""
    od = _cia402()[7]
    sizes = {od.INTEGER8: (1, True), od.INTEGER16: (2, True), od.INTEGER32: (4, True),
             od.UNSIGNED8: (1, False), od.UNSIGNED16: (2, False), od.UNSIGNED32: (4, False)}
    return [(obj.index, e.subindex, *sizes[e.data_type]) for obj in od.OBJECTS for e in obj.entries]


MAPPINGS = (0x60400010, 0x607A0020, 0x60410010, 0x60640020, 0x10010008, 0x60600008, 0x60810020,
            0x603F0010, 0x60650020, 0x10000020, 0x60400008, 0x607A0040, 0x20000020, 0)
CONTROLWORDS = (0x00, 0x06, 0x07, 0x0F, 0x1F, 0x5F, 0x10F, 0x80, 0x02, 0x0B, 0x3F, 0xFFFF)


class CanFrames:
    """Frames a CANopen device or host receives: valid, mutated, well-formed with extreme values."""

    def __init__(self, nodes: tuple[int, ...]) -> None:
        self.nodes = nodes
        self.entries = od_entries()
        self.codec = _cia402()[5]

    def value(self, rng: random.Random, size: int, signed: bool) -> bytes:
        raw = extreme(rng, size)
        if rng.random() < 0.2:
            raw = rng.choice((1, 2, 8, 16, 100, 1000, 2000, 10000, 50000)) & ((1 << (8 * size)) - 1)
        return raw.to_bytes(size, "little")

    def sdo_request(self, rng: random.Random) -> bytes:
        index, sub, size, signed = rng.choice(self.entries) if rng.random() < 0.9 else \
            (rng.choice((0x2000, 0x6040, 0x1F00, 0xFFFF, rng.randrange(0x10000))), rng.randrange(256), 4, False)
        kind = rng.randrange(10)
        head = struct.pack("<HB", index, sub)
        if index in (0x1600, 0x1A00) and sub and rng.random() < 0.7:
            payload = rng.choice(MAPPINGS).to_bytes(4, "little")
            return bytes([0x23]) + head + payload
        if index in (0x1400, 0x1800) and sub == 1 and rng.random() < 0.7:
            base = 0x200 if index == 0x1400 else 0x180
            cob = (base + rng.choice(self.nodes)) | rng.choice((0, 0, 0x80000000, 0x40000000, 0x20000000))
            return bytes([0x23]) + head + cob.to_bytes(4, "little")
        if kind <= 3:  # expedited download with the size given (the usual write)
            width = size if rng.random() < 0.8 else rng.choice((1, 2, 3, 4))
            return bytes([0x23 | (4 - width) << 2]) + head + self.value(rng, width, signed).ljust(4, b"\0")
        if kind == 4:
            return bytes([0x22]) + head + rng.randbytes(4)
        if kind == 5:
            return bytes([0x21]) + head + struct.pack("<I", rng.choice((0, 1, 4, 7, 8, 100, 0xFFFFFFFF)))
        if kind == 6:  # a download segment
            return bytes([rng.choice((0x00, 0x10)) | rng.randrange(8) << 1 | rng.randrange(2)]) + rng.randbytes(7)
        if kind == 7:
            return bytes([0x40]) + head + bytes(4)
        if kind == 8:
            return bytes([rng.choice((0x60, 0x70, 0xA0, 0xA4, 0xC0, 0xC4, 0xC6, 0x80))]) + head + rng.randbytes(4)
        return rng.randbytes(8)

    def well_formed(self, rng: random.Random) -> tuple[int, bytes]:
        node = rng.choice(self.nodes) if rng.random() < 0.9 else rng.choice((0, 3, 127))
        kind = rng.randrange(6)
        if kind == 0:
            command = rng.choice(tuple(self.codec.NMT_COMMANDS) + (rng.randrange(256),))
            return 0, bytes([command, rng.choice((0, node))])
        if kind in (1, 2):
            return 0x600 + node, self.sdo_request(rng)
        if kind == 3:
            cw = rng.choice(CONTROLWORDS)
            target = self.value(rng, 4, True)
            return 0x200 + node, struct.pack("<H", cw) + target
        if kind == 4:
            return 0x700 + rng.choice((0x7F, node)), bytes([rng.choice((0x05, 0x05, 0x7F, 0x04, 0x00, 0x85))])
        return 0x700 + node, bytes([0x05])

    def session(self, rng: random.Random) -> list[tuple[int, bytes]]:
        """A host's bring-up and a move, with extreme values slipped in."""
        node = rng.choice(self.nodes)
        sdo = 0x600 + node

        def write(index: int, sub: int, value: int, size: int = 4) -> tuple[int, bytes]:
            return sdo, bytes([0x23 | (4 - size) << 2]) + struct.pack("<HB", index, sub) + \
                (value & ((1 << (8 * size)) - 1)).to_bytes(size, "little").ljust(4, b"\0")

        frames = [(0, bytes([0x01, node]))] if rng.random() < 0.7 else []
        for _ in range(rng.randint(0, 3)):
            index, sub, size = rng.choice(((0x6081, 0, 4), (0x6083, 0, 4), (0x6084, 0, 4), (0x607D, 1, 4),
                                           (0x607D, 2, 4), (0x6065, 0, 4), (0x1017, 0, 2), (0x1016, 1, 4),
                                           (0x1800, 5, 2)))
            frames.append(write(index, sub, extreme(rng, size), size))
        frames.append(write(0x6060, 0, 1, 1))
        for cw in (0x06, 0x07, 0x0F):
            frames.append(write(0x6040, 0, cw, 2))
        for _ in range(rng.randint(1, 3)):
            frames.append(write(0x607A, 0, extreme(rng, 4)))
            frames.append(write(0x6040, 0, rng.choice((0x1F, 0x5F, 0x11F)), 2))
            frames.append(write(0x6040, 0, 0x0F, 2))
        if rng.random() < 0.5:  # the same over the RPDO
            frames.append((0x200 + node, struct.pack("<H", 0x1F) + extreme(rng, 4).to_bytes(4, "little")))
        return frames

    def burst(self, rng: random.Random) -> tuple[list[tuple[int, bytes]], str]:
        family = rng.randrange(6)
        if family == 0:
            return [(rng.randrange(0x800), rng.randbytes(rng.choice((0, 1, 2, 6, 8, rng.randint(0, 8)))))
                    for _ in range(rng.randint(1, 6))], "random frames"
        if family == 1:
            out = []
            for _ in range(rng.randint(1, 6)):
                can_id, data = self.well_formed(rng)
                data = mutate_bytes(rng, data)
                if rng.random() < 0.2:
                    can_id ^= 1 << rng.randrange(11)
                out.append((can_id, data))
            return out, "mutated valid frames"
        if family == 2:
            return [self.well_formed(rng) for _ in range(rng.randint(1, 6))], "well-formed, extreme values"
        if family == 3:
            return self.session(rng), "bring-up and moves, extreme values"
        if family == 4:
            can_id, data = self.well_formed(rng)
            return [(can_id, data[:rng.randint(0, len(data))] + rng.randbytes(rng.choice((0, 0, 1, 4))))], \
                "valid id, wrong length"
        bases = (0x080, 0x100, 0x180, 0x280, 0x380, 0x480, 0x580, 0x7E5, 0x7E4)
        return [(rng.choice(bases) + rng.choice((0, *self.nodes)), rng.randbytes(rng.randint(0, 8)))
                for _ in range(rng.randint(1, 4))], "frames other nodes send"


def encode_burst(frames: list[tuple[int, bytes]]) -> bytes:
    """A burst as bytes for the report: 2-byte id, 1-byte length, data, per frame."""
    return b"".join(struct.pack("<HB", can_id, len(data)) + data for can_id, data in frames)


class Cia402EmulatorFuzz(Decoder):
    name = "cia402.emulator"
    typed = ()  # on_frame never raises: malformed frames are counted in frame_errors

    def setup(self, work: Path) -> None:
        super().setup(work)
        _, _, Cia402Emulator, _, ManualClock, *_ = _cia402()
        self.inner_typed = (_cia402()[8],)
        self.channel = f"fuzz-{uuid.uuid4().hex[:8]}"
        self.swallowed = SwallowedExceptions().__enter__()
        self.emulator = Cia402Emulator(node_ids=(1, 2), channel=self.channel, clock=ManualClock(),
                                       initial_positions={1: 1000, 2: -1000}).start()
        self.frames = CanFrames((1, 2))

    def generate(self, rng: random.Random, i: int) -> Input:
        frames, family = self.frames.burst(rng)
        dt = rng.choice((0.0, 0.0, 0.0, 0.005, 0.005, 0.02, 0.1))
        return Input((frames, dt), family, encode_burst(frames))

    def run(self, item: Input) -> str:
        frames, dt = item.payload
        errors = self.emulator.frame_errors
        self.swallowed.caught.clear()
        for can_id, data in frames:
            self.emulator.on_frame(can_id, data)
        if dt:
            self.emulator.advance(dt)
        if self.swallowed.caught:
            raise Hidden(self.swallowed.caught[0], "swallowed by canopen's SDO server, which answers a general abort")
        return "typed" if self.emulator.frame_errors > errors else "accepted"

    def teardown(self, tally: Tally, rng: random.Random) -> None:
        can, *_ = _cia402()
        od = _cia402()[7]
        try:
            bus = can.Bus(interface="virtual", channel=self.channel, receive_own_messages=False)
            try:
                tally.notes.append(self._check(can, bus, od))
            finally:
                bus.shutdown()
        finally:
            self.emulator.stop()
            self.swallowed.__exit__()

    def _check(self, can: Any, bus: Any, od: Any) -> str:
        def expect(can_id: int, data: bytes, want_id: int, timeout: float = 1.0) -> bytes | None:
            bus.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                msg = bus.recv(0.05)
                if msg is not None and msg.arbitration_id == want_id:
                    return bytes(msg.data)
            return None

        boot = expect(0x000, bytes([0x81, 0]), 0x701)
        if boot != b"\x00":
            return f"serving: no boot-up of node 1 after an NMT reset (got {boot!r})"
        for node in (1, 2):
            reply = expect(0x600 + node, struct.pack("<BHB4x", 0x40, 0x1000, 0), 0x580 + node)
            want = struct.pack("<BHBI", 0x43, 0x1000, 0, od.DEVICE_TYPE)
            if reply != want:
                return f"serving: node {node} answered an upload of 0x1000 with {reply!r}, expected {want!r}"
            reply = expect(0x600 + node, struct.pack("<BHB4x", 0x40, 0x6041, 0), 0x580 + node)
            if reply is None or reply[:4] != struct.pack("<BHB", 0x4B, 0x6041, 0):
                return f"serving: node {node} answered an upload of the statusword with {reply!r}"
        return (f"serving: OK, after the fuzz ({self.emulator.frame_errors} frames counted as errors) both "
                f"drives booted on an NMT reset and answered SDO uploads of 0x1000 and 0x6041 on the bus")


def _fast_client_class() -> Any:
    _, Cia402Client, *_ = _cia402()

    class FastClient(Cia402Client):
        SDO_TIMEOUT = 0.05
        BOOTUP_TIMEOUT = 0.5
        STATE_TIMEOUT = 0.5
        SETPOINT_ACK_TIMEOUT = 0.3
        DRIVE_HEARTBEAT_MS = 30
        HEARTBEAT_TIMEOUT = 0.3
        HOST_HEARTBEAT_PERIOD = 0.03
        CONSUMER_TIMEOUT_MS = 250

    return FastClient


STATUSWORDS = (0x0237, 0x1237, 0x0637, 0x0233, 0x0231, 0x0250, 0x0240, 0x0208, 0x0218, 0x021F, 0x0000, 0xFFFF)


def client_frames(rng: random.Random, nodes: tuple[int, ...], host: int,
                  codec: Any) -> tuple[list[tuple[int, bytes]], str]:
    """What a host can receive: TPDOs, EMCY, heartbeats, stray SDO responses, echoes, anything."""
    out = []
    kinds = ("tpdo", "emcy", "heartbeat", "sdo", "echo", "random")
    family = rng.choice((*kinds, "mutated", "mix"))
    for _ in range(rng.randint(1, 4)):
        kind = family if family not in ("mix", "mutated") else rng.choice(kinds)
        node = rng.choice(nodes) if rng.random() < 0.9 else rng.choice((0, 7, 0x7F))
        if kind == "tpdo":
            word = rng.choice(STATUSWORDS) if rng.random() < 0.7 else rng.randrange(0x10000)
            frame = (0x180 + node, struct.pack("<H", word) + extreme(rng, 4).to_bytes(4, "little"))
        elif kind == "emcy":
            code = rng.choice((0x0000, 0x0001, 0x2310, 0x8611, 0x8130, 0x8210, 0xFF00, rng.randrange(0x10000)))
            frame = (0x080 + node, codec.encode_emcy(code, rng.randrange(256), rng.randbytes(rng.randint(0, 5))))
        elif kind == "heartbeat":
            frame = (0x700 + node, bytes([rng.choice((0x00, 0x04, 0x05, 0x05, 0x7F, 0x85, 0xFF, rng.randrange(256)))]))
        elif kind == "sdo":
            frame = (0x580 + node, rng.randbytes(8))
        elif kind == "echo":
            frame = rng.choice(((0x000, bytes([0x01, 0])), (0x200 + node, rng.randbytes(6)),
                                (0x600 + node, rng.randbytes(8)), (0x700 + host, bytes([0x05]))))
        else:
            frame = (rng.randrange(0x800), rng.randbytes(rng.randint(0, 8)))
        if family == "mutated" or rng.random() < 0.1:
            frame = (frame[0], mutate_bytes(rng, frame[1]))
        out.append(frame)
    return out, family


class Cia402ClientFrames(Decoder):
    name = "cia402.client.frames"

    def setup(self, work: Path) -> None:
        super().setup(work)
        _, _, Cia402Emulator, JointScaling, _, codec, default_joints, _, Cia402Error = _cia402()
        self.typed = self.inner_typed = (Cia402Error,)
        self.swallowed = SwallowedExceptions().__enter__()
        self.codec = codec
        scaling = JointScaling(counts_per_rev=4096, gear_ratio=100.0)
        self.joints = default_joints(scaling)
        start = {1: math.radians(70), 2: math.radians(120), 3: 0.0, 4: 0.1, 5: -0.1, 6: 0.2}
        channel = f"fuzz-{uuid.uuid4().hex[:8]}"
        counts = {n: scaling.to_counts(r) for n, r in start.items()}
        self.emulator = Cia402Emulator(channel=channel, initial_positions=counts)
        self.emulator.start()
        self.client = _fast_client_class()(self.joints, interface="virtual", channel=channel)
        self.client.start()
        self.nodes = tuple(j.node_id for j in self.joints)

    def generate(self, rng: random.Random, i: int) -> Input:
        frames, family = client_frames(rng, self.nodes, self.client.HOST_NODE_ID, self.codec)
        return Input(frames, family, encode_burst(frames))

    def run(self, item: Input) -> str:
        client = self.client
        errors = client.frame_errors
        typed = False
        for can_id, data in item.payload:
            client.network.notify(can_id, bytearray(data), time.time())
        for _ in range(50):
            try:
                client.check()
                break
            except self.typed:
                typed = True
        try:
            client.read()
            client.state("j1")
        except self.typed:
            typed = True
        if self.swallowed.caught:
            raise Hidden(self.swallowed.caught.pop(0), "logged by canopen instead of raised")
        return "typed" if typed or client.frame_errors > errors else "accepted"

    def teardown(self, tally: Tally, rng: random.Random) -> None:
        client = self.client
        try:
            time.sleep(0.5)  # the drives' own TPDOs and heartbeats bring the client's view back
            for _ in range(10_000):
                try:
                    client.check()
                    break
                except self.typed:
                    pass
            target = math.radians(80)
            reached = client.move_to("j1", target, timeout=5.0)
            if abs(reached - target) > math.radians(0.5):
                tally.notes.append(f"serving: j1 reached {math.degrees(reached):.2f} deg, told 80 deg")
            else:
                tally.notes.append(f"serving: OK, after the fuzz ({client.frame_errors} frames screened out, "
                                   f"{len(client.error_log)} errors reported) j1 moved to 80 deg and read back "
                                   f"{math.degrees(reached):.2f} deg")
        finally:
            client.close()
            self.emulator.stop()
            self.swallowed.__exit__()


class ScriptedResponses:
    """Answers each SDO request with the next scripted response, made from the request."""

    def __init__(self, sizes: dict[tuple[int, int], int]) -> None:
        self.sizes = sizes
        self.script: list[tuple[str, int]] = []
        self.notify: Callable[[int, bytes], None] | None = None
        self.toggle = 0

    def __call__(self, msg: Any) -> None:
        can_id, request = msg.arbitration_id, bytes(msg.data)
        if not 0x600 < can_id < 0x680 or not request or request[0] & 0xE0 == 0x80 or not self.script:
            return  # not an SDO request, an abort (never answered), or the script is over
        kind, seed = self.script.pop(0)
        rng = random.Random(seed)
        node = can_id - 0x600
        reply_id = 0x580 + node
        valid = self.valid(request, rng)
        if kind == "silence":
            return
        if kind == "valid":
            data = valid
        elif kind == "segmented":
            size = rng.choice((0, 1, 2, 4, 7, 8, 100, 0xFFFFFFFF))
            data = bytes([0x41]) + request[1:4] + struct.pack("<I", size) if request[0] & 0xE0 == 0x40 else valid
        elif kind == "no-size":
            data = bytes([0x42]) + request[1:4] + rng.randbytes(4)
        elif kind == "abort":
            code = rng.choice((0x06020000, 0x06090011, 0x08000000, 0x05040000, rng.getrandbits(32)))
            data = bytes([0x80]) + request[1:4] + struct.pack("<I", code)
        elif kind == "mutated":
            data = mutate_bytes(rng, valid)
        elif kind == "random":
            data = rng.randbytes(8)
        elif kind == "wrong-index":
            data = valid[:1] + rng.randbytes(3) + valid[4:]
        elif kind == "wrong-length":
            data = valid[:rng.randint(0, 7)] if rng.random() < 0.5 else valid + rng.randbytes(rng.randint(1, 4))
        elif kind == "wrong-node":
            reply_id = 0x580 + rng.choice((1, 2, 3, 4, 5, 6, 7, 0x7F))
            data = valid
        elif kind == "command":
            data = bytes([rng.randrange(256)]) + valid[1:]
        else:  # "twice": this reply and a stale copy for the next request
            data = valid
            self.notify(reply_id, data)
        self.notify(reply_id, data)

    def valid(self, request: bytes, rng: random.Random) -> bytes:
        command = request[0] & 0xE0
        if command == 0x40:  # upload initiate: expedited with the size of the variable
            index, sub = struct.unpack_from("<HB", request, 1)
            size = self.sizes.get((index, sub), 4)
            value = extreme(rng, size).to_bytes(size, "little").ljust(4, b"\0")
            return bytes([0x43 | (4 - size) << 2]) + request[1:4] + value
        if command == 0x60:  # upload segment: a last segment of random bytes
            n = rng.randint(0, 7)
            return bytes([request[0] & 0x10 | (7 - n) << 1 | rng.choice((1, 1, 0))]) + rng.randbytes(n).ljust(7, b"\0")
        if command == 0x20:  # download initiate
            return bytes([0x60]) + request[1:4] + bytes(4)
        if command == 0x00:  # download segment
            return bytes([0x20 | request[0] & 0x10]) + bytes(7)
        return rng.randbytes(8)


SDO_KINDS = ("valid", "valid", "valid", "segmented", "no-size", "abort", "mutated", "mutated", "random",
             "wrong-index", "wrong-length", "wrong-node", "command", "twice", "silence")


class Cia402ClientSdo(Decoder):
    name = "cia402.client.sdo"

    def setup(self, work: Path) -> None:
        super().setup(work)
        can, Cia402Client, _, JointScaling, _, _, default_joints, _, Cia402Error = _cia402()
        self.typed = self.inner_typed = (Cia402Error,)
        self.swallowed = SwallowedExceptions().__enter__()

        class ScriptBus(can.BusABC):
            """A bus whose every sent frame goes to `on_send`; nothing is ever received."""

            def __init__(self) -> None:
                super().__init__(channel="fuzz-script")
                self.channel_info = "scripted SDO responses"
                self.on_send: Callable[[Any], None] | None = None

            def send(self, msg: Any, timeout: float | None = None) -> None:
                if self.on_send is not None:
                    self.on_send(msg)

            def _recv_internal(self, timeout: float | None) -> tuple[None, bool]:
                time.sleep(min(0.05 if timeout is None else timeout, 0.05))
                return None, False

        self.bus = ScriptBus()
        sizes = {(i, s): size for i, s, size, _ in od_entries()}
        self.responses = ScriptedResponses(sizes)
        self.joints = default_joints(JointScaling(counts_per_rev=4096, gear_ratio=100.0))
        self.client = Cia402Client(self.joints, bus=self.bus, host_heartbeat="manual",
                                   timeouts={"SDO_TIMEOUT": 0.0005, "SDO_ATTEMPTS": 2})
        self.client.connect()
        self.responses.notify = lambda can_id, data: self.client.network.notify(can_id, bytearray(data), time.time())
        self.bus.on_send = self.responses

    def generate(self, rng: random.Random, i: int) -> Input:
        op = rng.choice((("identity", rng.choice(self.joints).name), ("state", rng.choice(self.joints).name),
                         ("positions",), ("read", rng.choice((0x1000, 0x6502, 0x1017, 0x6061, 0x6064, 0x6041, 0x1018))),
                         ("write", rng.choice(((0x6040, 0, 0x0F), (0x607A, 0, -5), (0x1017, 0, 50), (0x6060, 0, 1))))))
        script = [(rng.choice(SDO_KINDS), rng.getrandbits(32)) for _ in range(rng.randint(1, 8))]
        raw = json.dumps([op, script]).encode()
        return Input((op, script), f"{op[0]}: {script[0][0]} first", raw)

    def run(self, item: Input) -> str:
        op, script = item.payload
        self.responses.script = list(script)
        client = self.client
        if op[0] == "identity":
            client.identity(op[1])
        elif op[0] == "state":
            client.state(op[1])
        elif op[0] == "positions":
            client.read()
        elif op[0] == "read":
            client.sdo.read(1, op[1], 1 if op[1] == 0x1018 else 0)
        else:
            client.sdo.write(1, *op[1])
        if self.swallowed.caught:
            raise Hidden(self.swallowed.caught.pop(0), "logged by canopen instead of raised")
        return "accepted"

    def teardown(self, tally: Tally, rng: random.Random) -> None:
        self.client.close()
        self.bus.shutdown()
        self.swallowed.__exit__()


# --- values and trees for the file readers ----------------------------------------------------

LONG = "x" * 20_000


def random_scalar(rng: random.Random, json_like: bool) -> Any:
    import datetime

    pool: list[Any] = [0, 1, -1, 7, 2**31, 2**32, 2**63 - 1, -(2**63), 2**64, 10**30, -(10**30),
                       0.0, -0.0, 0.5, 1e-300, 1e300, math.inf, -math.inf, math.nan, 1.5e-8,
                       True, False, "", "x", "1.5", "sim", "PCG64", "pointing.checkpoint", LONG,
                       "\u0000", "\u00e9\u4e2d", "\U0001F600", " ", "[1, 2]", "NaN"]
    if json_like:
        pool += [None, "\ud800", "\udfff"]
    else:
        pool += [datetime.datetime(1979, 5, 27, 7, 32), datetime.date(1979, 5, 27), datetime.time(7, 32),
                 datetime.datetime(2026, 12, 13, 10, 0, tzinfo=datetime.UTC)]
    return rng.choice(pool)


def random_value(rng: random.Random, json_like: bool, depth: int = 0) -> Any:
    r = rng.random()
    if r < 0.62 or depth > 3:
        return random_scalar(rng, json_like)
    if r < 0.78:
        return [random_value(rng, json_like, depth + 1) for _ in range(rng.randint(0, 4))]
    if r < 0.90:
        return {rng.choice(("a", "x", "format", "version", "", "0", "j1", "state", "é", "a.b")):
                random_value(rng, json_like, depth + 1) for _ in range(rng.randint(0, 3))}
    if r < 0.97:
        value: Any = rng.choice((0.0, 1, "x", []))
        for _ in range(rng.choice((9, 10, 12, 30, 60))):
            value = [value] if rng.random() < 0.7 else {"a": value}
        return value
    return [rng.choice((0.0, 1.0, 1)) for _ in range(rng.choice((100, 1000, 10_000)))]


def positions(tree: Any, rng: random.Random) -> tuple[Any, Any] | None:
    """A random (container, key) inside `tree`: walks down, stopping at each level by chance."""
    container, key = None, None
    node = tree
    while isinstance(node, (dict, list)) and node:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        container, key = node, rng.choice(keys)
        node = node[key]
        if rng.random() < 0.35:
            break
    return None if container is None else (container, key)


ODD_KEYS = ("unknown", "x", "", " ", "format", "version", "build", "é", "a.b", "0", "__class__", "sha256")


def mutate_tree(rng: random.Random, tree: Any, json_like: bool) -> str:
    """Change `tree` in place at one random position; returns what was done."""
    spot = positions(tree, rng)
    if spot is None:
        return "empty"
    container, key = spot
    old = container[key]
    op = rng.randrange(11)
    if op <= 3:
        container[key] = random_value(rng, json_like)
        return "value of another type"
    if op == 4:
        del container[key]
        return "removed"
    if op == 5 and isinstance(container, dict):
        container[rng.choice(ODD_KEYS)] = random_value(rng, json_like)
        return "key added"
    if op == 6:
        container[key] = [old] if rng.random() < 0.5 else {"a": old}
        return "wrapped"
    if op == 7 and isinstance(old, list):
        if old and rng.random() < 0.5:
            del old[rng.randrange(len(old)):]
        else:
            old.extend(copy.deepcopy(old[:rng.randint(1, 3)]) if old else [random_value(rng, json_like)])
        return "list resized"
    if op == 8 and isinstance(old, (int, float)) and not isinstance(old, bool):
        container[key] = rng.choice((-old, old + 1, old - 1, old * 1e9, old * 1e-9, 0, math.nan, math.inf,
                                     float(old), int(old) if math.isfinite(old) else 0, 2**63, -(2**63)))
        return "number changed"
    if op == 9:
        other = positions(tree, rng)
        if other is not None:
            container[key] = copy.deepcopy(other[0][other[1]])
            return "value of another field"
    if isinstance(old, str):
        container[key] = rng.choice((old[:rng.randint(0, len(old))], old + "x", old.upper(), old * 3, ""))
        return "text changed"
    container[key] = random_value(rng, json_like)
    return "value of another type"


def nested_text(rng: random.Random) -> str:
    depth = rng.choice((9, 10, 30, 200, 1000, 5000, 50_000))
    return rng.choice(("[" * depth + "]" * depth, "[" * depth + "1" + "]" * depth))


TOML_VALUES = ("1e400", "-1e400", "nan", "+inf", "-0.0", "0x7FFFFFFFFFFFFFFFFF", "99999999999999999999999999999",
               "1979-05-27T07:32:00Z", "07:32:00", "1979-05-27", "true", '"\\u0000"', "'''multi\nline'''",
               "[1, 'a', {x = 1}]", "{}", "[]", '"\\ud800"', "0b101", "1_000", "[[1, 2], [3]]", "{a = {b = 1}}",
               "[1.0, 2.0, 3.0]", "[30.0, 110.0]", '"sim"', "0o777", "1979-05-27 07:32:00", "[ ]", "{ x = [] }",
               "9" * 4300, "9" * 4301, "-" + "9" * 5000, "0x" + "F" * 2000, "1" + "0" * 5000 + ".0",
               "[" + "9" * 5000 + "]")


def toml_text_value(rng: random.Random) -> str:
    r = rng.random()
    if r < 0.15:
        return nested_text(rng)
    if r < 0.22:
        depth = rng.choice((9, 20, 300, 3000))
        return "{a = " * depth + "1" + "}" * depth
    if r < 0.27:
        return "[" + ", ".join(["1.0"] * rng.choice((100, 1000, 20_000))) + "]"
    if r < 0.30:
        return '"' + "x" * rng.choice((1000, 100_000)) + '"'
    return rng.choice(TOML_VALUES)


TOML_TOKENS = (b"[", b"]", b"=", b'"', b"\n[x]\n", b"\n", b"{", b"}", b",", b".", b"'''", b"#", b"\\", b"\xff",
               b"\xc3", b"\x00", b"nan", b"1e400")


def toml_mutation(rng: random.Random, text: str, tree: dict[str, Any]) -> tuple[bytes, str]:
    """A mutated TOML file made from a valid one (`text`, parsed as `tree`)."""
    import tomli_w

    family = rng.randrange(10)
    if family <= 2:
        return mutate_bytes(rng, text.encode(), tokens=TOML_TOKENS), "bytes of the TOML"
    if family <= 5:
        data = copy.deepcopy(tree)
        how = mutate_tree(rng, data, json_like=False)
        if rng.random() < 0.2:
            how += ", " + mutate_tree(rng, data, json_like=False)
        try:
            return tomli_w.dumps(data).encode(), f"tree: {how}"
        except (TypeError, ValueError, RecursionError):
            return text.encode(), "tree: could not be written, the valid file"
    lines = text.split("\n")
    if family <= 7:
        single = [i for i, line in enumerate(lines) if " = " in line and not line.rstrip().endswith("[")]
        if single:
            i = rng.choice(single)
            key = lines[i].split(" = ", 1)[0]
            lines[i] = f"{key} = {toml_text_value(rng)}"
            return "\n".join(lines).encode(), "value text replaced"
    if family == 8:
        headers = [i for i, line in enumerate(lines) if line.startswith("[")] or [0]
        i = rng.choice(headers) + 1
        key = rng.choice(("unknown", "a", "hue_deg", "j1", "seed", "backend", "x.y", '"quoted key"'))
        lines.insert(i, rng.choice((f"{key} = {toml_text_value(rng)}", f"[{key}]", f"[[{key}]]", lines[i - 1])))
        return "\n".join(lines).encode(), "line inserted"
    if rng.random() < 0.1:
        return text.encode() + b"#" * (1 << 20) + b"\n", "over-size file"
    return text.encode(), "the valid file"


class TomlReader(Decoder):
    """A reader of a TOML file: seeds, a path in tmpfs, mutations."""

    typed = (ConfigError,)
    seeds: list[tuple[str, Any]]

    def setup(self, work: Path) -> None:
        import tomllib

        super().setup(work)
        self.path = work / f"{self.name}.toml"
        self.parsed = [(text, tomllib.loads(text), mode) for text, mode in self.seeds]

    def generate(self, rng: random.Random, i: int) -> Input:
        text, tree, mode = rng.choice(self.parsed)
        raw, how = toml_mutation(rng, text, tree)
        return Input((raw, mode), coarse(how), raw, how)


class ConfigFuzz(TomlReader):
    name = "config"

    def setup(self, work: Path) -> None:
        import tomli_w

        from hal.registry import BACKENDS
        from pointing.setup import config

        defaults = config.as_dict(config.load(None))
        seeds = [(tomli_w.dumps(defaults), False)]
        for name, descriptor in BACKENDS.items():
            data = dict(defaults, backend=name)
            data[descriptor.section] = descriptor.options_model().model_dump(mode="json", exclude_none=True)
            seeds.append((tomli_w.dumps(data), False))
        with tarfile.open(OLD_RUN) as tar:
            seeds.append((tar.extractfile("config.toml").read().decode(), True))  # retired keys: recorded
        self.seeds = seeds
        self.load = config.load
        super().setup(work)

    def run(self, item: Input) -> str:
        raw, recorded = item.payload
        self.path.write_bytes(raw)
        self.load(self.path, recorded=recorded)
        return "accepted"


class CalibrationFuzz(TomlReader):
    name = "calibration"

    def setup(self, work: Path) -> None:
        from calibration import calfile
        from calibration.schema import (
            Calibration,
            CameraCal,
            ColourCal,
            CoverCal,
            EyeCal,
            JointLimitsCal,
            RestCal,
            ScaleCal,
            WorkspaceCal,
        )

        full = Calibration(
            created="2026-12-13T10:00:00+00:00", devices={"backend": "serial", "port": "/dev/ttyUSB0", "ids": "1-6"},
            camera=CameraCal(width_px=640, height_px=480, settings={"exposure": "100", "fourcc": "MJPG"},
                             frame_png="f.png"),
            hand=ColourCal(hue_deg=(15.0, 45.0), saturation_min=0.45, value_min=0.35, region_px=(320.0, 240.0),
                           area_px=150),
            object=ColourCal(hue_deg=(350.0, 10.0), saturation_min=0.5, value_min=0.3, region_px=(100.0, 80.0),
                             area_px=90),
            workspace=WorkspaceCal(box_px=(40.0, 30.0, 600.0, 450.0), residual_px=0.8, poses=12,
                                   plane_to_image=((900.0, 0.0, 320.0), (0.0, -900.0, 240.0), (0.0, 0.0, 1.0))),
            limits=JointLimitsCal(j1_deg=(30.0, 110.0), j2_deg=(60.0, 180.0)),
            rest=RestCal(pose_deg=(105.0, 70.0), hand_px=(500.0, 400.0), radius_px=25.0),
            eye=EyeCal(offset_m=0.34, pixel=(-50.0, 240.0)), scale=ScaleCal(px_per_m=1100.0),
            cover=CoverCal(threshold_px=9.0))
        minimal = Calibration(created="2026-12-13T10:00:00+00:00", devices={"backend": "sim"})
        seeds = []
        for cal in (full, minimal):
            path = work / "seed-calibration.toml"
            if path.exists():
                path.unlink()
            calfile.write(path, cal)
            text = path.read_text()
            seeds += [(text, True), (text, True), (text, False)]
        self.seeds = seeds
        self.read = calfile.read
        super().setup(work)

    def run(self, item: Input) -> str:
        raw, check_hash = item.payload
        self.path.write_bytes(raw)
        self.read(self.path, check_hash=check_hash)
        return "accepted"


# --- checkpoints -----------------------------------------------------------------------------

NPY_MAGIC = b"\x93NUMPY"


def npy_bytes(array: Any) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, np.asanyarray(array), allow_pickle=True)
    return buffer.getvalue()


def npy_parts(member: bytes) -> tuple[str, bytes]:
    """(header text, data) of one .npy member (version 1 headers, as numpy writes them)."""
    length = struct.unpack_from("<H", member, 8)[0]
    return member[10:10 + length].decode("latin1"), member[10 + length:]


def npy_with_header(header: str, data: bytes, version: tuple[int, int] = (1, 0)) -> bytes:
    text = header.encode("latin1", "replace")
    pad = (-(len(NPY_MAGIC) + 4 + len(text) + 1)) % 64
    text = text + b" " * pad + b"\n"
    size = struct.pack("<H", len(text) & 0xFFFF) if version[0] == 1 else struct.pack("<I", len(text))
    return NPY_MAGIC + bytes(version) + size + text + data


def build_zip(members: list[tuple[str, bytes]]) -> bytes:
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # duplicate names are one of the mutations
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED, allowZip64=True) as archive:
            for name, data in members:
                archive.writestr(name, data)
    return buffer.getvalue()


DESCRS = ("<f8", "<i8", "|b1", "<U5", "|O", "<c16", "|S3", "<M8[s]", "|V8", "<f2", ">f8", "<u8", "xyz", "", "<f8<",
          "[('a', '<f8')]", "<U0", "|u1", "<i4")
SHAPES = ("()", "(0,)", "(1,)", "(4,)", "(87, 87)", "(87,)", "(2**40,)", "(1099511627776,)", "(-1,)", "(4, 'a')",
          "(3, 3, 3)", "(100000000,)", "(2, -2)", "None", "(1.5,)", "(0, 0)", "(70216,)", "(9223372036854775807,)")
ODD_NAMES = ("map", "map.", "map..mran", "map.mran", "map.mran.theta.x", "meta.x", "x", "map.format.x", ".",
             "map.mran.P.T", "map. mran", "map.mran\u00e9", "", "meta", "map.format", "map.mran.format")
TEXT_POOL = ("\ud800", "\udfff", "\x00", "\t", "\n", '"', "\\", "{", "[", "}", "]", ",", ":", "\u00e9", "\U0001F600",
             "\uffff", "\\u0000", "\\ud800", "NaN", "Infinity", "-", "1e400", "9" * 5000, "null", "true", "\\x41")


def mutate_text(rng: random.Random, text: str) -> str:
    chars = list(text)
    for _ in range(rng.choice((1, 1, 2, 3, 5))):
        n = len(chars)
        at = rng.randint(0, n)
        op = rng.randrange(6)
        if op == 0:
            del chars[at:at + rng.randint(1, 10)]
        elif op == 1:
            chars[at:at] = list(rng.choice(TEXT_POOL))
        elif op == 2:
            del chars[at:]
        elif op == 3 and n:
            a = rng.randrange(n)
            chars[at:at] = chars[a:a + rng.randint(1, 200)]
        elif op == 4 and at < n:
            chars[at] = rng.choice(TEXT_POOL)
        else:
            chars[at:at] = list(nested_text(rng))
    return "".join(chars)


class CheckpointSeed:
    def __init__(self, data: bytes) -> None:
        self.data = data
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            self.members = [(name, archive.read(name)) for name in archive.namelist()]
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            self.arrays = {k: npz[k] for k in npz.files}
        meta = self.arrays["meta"]
        # UTF-8 bytes since the checkpoints' compact format; numpy text before it
        self.meta_text = meta.tobytes().decode("utf-8") if meta.dtype == np.uint8 else str(meta)
        self.config_hash = json.loads(self.meta_text)["config_hash"]


def weird_array(rng: random.Random, like: np.ndarray) -> np.ndarray:
    r = rng.randrange(12)
    try:
        if r == 0:
            return like.astype(rng.choice((np.float32, np.float16, np.int8, np.uint64, np.bool_, np.complex128,
                                           "U3", "S3", object, np.int64, np.float64)))
        if r == 1:
            shape = rng.choice(((), (0,), (1,), like.shape + (1,), like.shape[::-1], (like.size,), (2, 2, 2), (0, 0)))
            return np.zeros(shape, like.dtype)
        if r == 2 and like.dtype.kind == "f" and like.size:
            out = like.copy()
            odd = rng.choice((math.nan, math.inf, -math.inf, -0.0, 1e308, -1e308, 5e-324))
            out.flat[rng.randrange(like.size)] = odd
            return out
        if r == 3 and like.dtype.kind in "fiu":
            return like * rng.choice((-1, 1e200, 0, 2, 1e-300)) if like.dtype.kind == "f" else like * -1
        if r == 4:
            return np.array(random_scalar(rng, json_like=True) if rng.random() < 0.7 else rng.choice((1, 1.0, "x")))
        if r == 5:
            return np.array(rng.choice(("text", b"bytes", "pointing.checkpoint", "pointing.mran", "")))
        if r == 6:
            return np.zeros(2, dtype=[("a", "<f8")])
        if r == 7:
            return np.array("2020-01-01", dtype="M8[D]")
        if r == 8:
            return np.array(rng.choice((2**63 - 1, -(2**63)))) if rng.random() < 0.5 else np.array(2**64 - 1, np.uint64)
        if r == 9 and like.ndim == 2:
            out = like.copy()
            if out.size:
                out[0, -1] += 1.0  # no longer symmetric
            return out if rng.random() < 0.5 else -like
        if r == 10 and like.ndim == 1:
            return like[: rng.randrange(like.size + 1)]
        if r == 10 and like.ndim == 2:
            return like[:-1, :-1] if rng.random() < 0.5 else like[:, :-1]
        return np.array([like, like]) if like.ndim < 3 else like
    except (TypeError, ValueError, OverflowError):
        return np.array(rng.choice((0, 0.5, "x")))


class CheckpointFuzz(Decoder):
    name = "checkpoint"
    typed = (ConfigError,)

    def setup(self, work: Path) -> None:
        from pointing.run import checkpoint

        super().setup(work)
        self.read = checkpoint.read
        with tarfile.open(OLD_RUN) as tar:
            old = tar.extractfile("checkpoint.npz").read()
        old_path = work / "old-checkpoint.npz"
        old_path.write_bytes(old)
        loaded = checkpoint.read(old_path)
        this_path = work / "this-checkpoint.npz"
        document = loaded.document.model_copy(update={"build": checkpoint.this_build()})
        checkpoint.write(this_path, document, loaded.map_arrays)
        self.seeds = [CheckpointSeed(old), CheckpointSeed(this_path.read_bytes())]
        self.path = work / "checkpoint.npz"

    def generate(self, rng: random.Random, i: int) -> Input:
        seed = rng.choice(self.seeds)
        raw, how = self.mutated(rng, seed)
        r = rng.random()
        expected = seed.config_hash if r < 0.3 else (rng.randbytes(32).hex() if r < 0.45 else None)
        return Input((raw, expected), coarse(how), raw, how)

    def mutated(self, rng: random.Random, seed: CheckpointSeed) -> tuple[bytes, str]:
        family = rng.randrange(16)
        members = list(seed.members)
        if family == 0:
            return mutate_bytes(rng, seed.data), "bytes of the archive"
        if family == 1:
            return mutate_bytes(rng, seed.data, start=max(0, len(seed.data) - 4000)), "bytes of the zip directory"
        if family == 2:
            return seed.data[:rng.randint(0, len(seed.data) - 1)], "truncated archive"
        if family == 3:
            i = rng.randrange(len(members))
            name, data = members[i]
            # a small member anywhere, a large one (meta, P) in its header and first bytes
            changed = mutate_bytes(rng, data) if len(data) < 4096 else mutate_bytes(rng, data[:256]) + data[256:]
            members[i] = (name, changed)
            return build_zip(members), f"bytes of .npy member {name} in a sound zip"
        if family == 4:
            i = rng.randrange(len(members))
            name, data = members[i]
            header, body = npy_parts(data)
            if rng.random() < 0.7:
                descr, order, shape = rng.choice(DESCRS), rng.choice(("False", "True", "'x'", "0")), rng.choice(SHAPES)
                header = f"{{'descr': {descr!r}, 'fortran_order': {order}, 'shape': {shape}, }}"
            else:
                header = mutate_text(rng, header)
            version = rng.choice(((1, 0), (1, 0), (2, 0), (3, 0), (9, 9)))
            if rng.random() < 0.3:
                body = body[:rng.randint(0, len(body))]
            members[i] = (name, npy_with_header(header, body, version))
            return build_zip(members), f".npy header of {name} rewritten"
        if family in (5, 6, 7):
            arrays = dict(seed.arrays)
            key = rng.choice([k for k in arrays if k != "meta"])
            how = self.change_arrays(rng, arrays, key)
            return self.archive(arrays), how
        meta = seed.meta_text
        if family in (8, 9, 10, 11):
            document = json.loads(meta)
            how = mutate_tree(rng, document, json_like=True)
            if rng.random() < 0.2:
                how += ", " + mutate_tree(rng, document, json_like=True)
            text = json.dumps(document, sort_keys=True)
            return self.archive(dict(seed.arrays, meta=np.array(text))), f"meta: {how}"
        if family in (12, 13):
            return self.archive(dict(seed.arrays, meta=np.array(mutate_text(rng, meta)))), "meta text mutated"
        if family == 14:
            document = json.loads(meta)
            spot = positions(document, rng)
            if spot is not None:
                spot[0][spot[1]] = "__SPLICE__"
            splice = rng.choice((nested_text(rng), "9" * rng.choice((400, 4300, 5000, 100_000)), "1e400", "-1e400",
                                 "NaN", "Infinity", '"\\ud800"', '"\\u0000"', '"' + "\t" + '"', "1.0e-400",
                                 "-0", "[" + ",".join(["0.5"] * 50_000) + "]", '{"a": 1, "a": 2}'))
            text = json.dumps(document, sort_keys=True).replace('"__SPLICE__"', splice, 1)
            return self.archive(dict(seed.arrays, meta=np.array(text))), "meta: odd JSON spliced in"
        head = '{"format":"pointing.checkpoint","version":'
        documents = ("[]", "null", "1", '"x"', "", head + "2}", head + "1}", head + "1.0}", head + "true}",
                     head + "1e400}", head + "9" * 5000 + "}")
        variants = (lambda: np.array(meta.encode("utf-8")), lambda: np.array([meta]), lambda: np.array(1),
                    lambda: np.array(meta, dtype=object), lambda: np.array(rng.choice(documents)))
        return self.archive(dict(seed.arrays, meta=rng.choice(variants)())), "meta of another type or document"

    def change_arrays(self, rng: random.Random, arrays: dict[str, np.ndarray], key: str) -> str:
        r = rng.random()
        if r < 0.55:
            arrays[key] = weird_array(rng, arrays[key])
            return f"array {key} of another dtype, shape or content"
        if r < 0.7:
            del arrays[key]
            return f"array {key} removed"
        if r < 0.85:
            arrays[rng.choice(ODD_NAMES)] = weird_array(rng, arrays[key]) if rng.random() < 0.5 else arrays[key]
            return "array added under an odd name"
        if r < 0.95:
            arrays[rng.choice(ODD_NAMES)] = arrays.pop(key)
            return f"array {key} renamed"
        # one unit fewer, consistently: still a valid map
        m, d = int(arrays["map.mran.n_outputs"]), int(arrays["map.mran.n_inputs"])
        theta = arrays["map.mran.theta"]
        n = theta.size - (m + d + 1)
        if n >= m and m:
            arrays["map.mran.theta"] = theta[:n]
            arrays["map.mran.P"] = arrays["map.mran.P"][:n, :n]
            arrays["map.mran.prune_counts"] = arrays["map.mran.prune_counts"][:-1]
        return "the map one unit smaller, consistently"

    def archive(self, arrays: dict[str, np.ndarray]) -> bytes:
        return build_zip([(f"{k}.npy", npy_bytes(v)) for k, v in arrays.items()])

    def run(self, item: Input) -> str:
        raw, expected = item.payload
        self.path.write_bytes(raw)
        self.read(self.path, expected_config_hash=expected)
        return "accepted"


# --- the program -----------------------------------------------------------------------------

DECODERS: dict[str, Callable[[], Decoder]] = {
    "dxl.status": DxlStatus,
    "dxl.instruction": DxlInstruction,
    "dxl.emulator": DxlEmulator,
    "dxl.sequences": DxlSequences,
    "cia402.emulator": Cia402EmulatorFuzz,
    "cia402.client.frames": Cia402ClientFrames,
    "cia402.client.sdo": Cia402ClientSdo,
    "config": ConfigFuzz,
    "calibration": CalibrationFuzz,
    "checkpoint": CheckpointFuzz,
}


def report(tallies: list[Tally], by_family: bool) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(width=200)
    table = Table(title="Fuzz campaign: what came out of each decoder")
    for column in ("decoder", "inputs", "seconds", "inputs/s", "in decoder", "slowest ms", "typed errors",
                   "accepted", "untyped", "serving after"):
        table.add_column(column, justify="left" if column == "decoder" else "right")
    for t in tallies:
        rate = t.inputs / t.seconds if t.seconds else float("nan")
        share = t.decoder_seconds / t.seconds if t.seconds else float("nan")
        table.add_row(t.name, f"{t.inputs:,}", f"{t.seconds:.1f}", f"{rate:,.0f}", f"{share:.0%}",
                      f"{t.slowest_s * 1e3:.1f}", f"{t.typed:,}", f"{t.accepted:,}",
                      f"[bold red]{t.untyped:,}[/]" if t.untyped else "0",
                      f"[bold red]{t.check}[/]" if t.check == "FAILED" else t.check)
    console.print(table)
    findings = [(t.name, f) for t in tallies for f in t.findings.values()]
    if findings:
        ft = Table(title="Untyped exceptions (first input of each kind)")
        for column in ("decoder", "exception", "count", "raised at", "family", "example input", "message"):
            ft.add_column(column, overflow="fold")
        for name, f in findings:
            example = short_hex(f.example) + (f"\n(saved: {f.saved})" if f.saved else "")
            ft.add_row(name, f.type, f"{f.count:,}", f.where, f.family, example, f.message)
        console.print(ft)
    else:
        console.print("No untyped exception.")
    misplaced = [(t.name, f) for t in tallies for f in t.misplaced.values()]
    if misplaced:
        mt = Table(title="Typed errors caught where they should not go (counted as typed above)")
        for column in ("decoder", "exception", "count", "raised at", "family", "example input", "message"):
            mt.add_column(column, overflow="fold")
        for name, f in misplaced:
            mt.add_row(name, f.type, f"{f.count:,}", f.where, f.family, short_hex(f.example), f.message)
        console.print(mt)
    for t in tallies:
        for note in t.notes:
            console.print(f"{t.name}: {note}")
    if by_family:
        for t in tallies:
            ft = Table(title=f"{t.name}: inputs by family and outcome")
            for column in ("family", "typed", "accepted", "untyped"):
                ft.add_column(column, justify="left" if column == "family" else "right")
            for family in sorted({fam for fam, _ in t.families}):
                ft.add_row(family, *(f"{t.families[(family, o)]:,}" for o in ("typed", "accepted", "untyped")))
            console.print(ft)


def result(tallies: list[Tally]) -> Result:
    """Untyped exceptions against inputs (the campaign's verdict), and each decoder's rate."""
    inputs, untyped = sum(t.inputs for t in tallies), sum(t.untyped for t in tallies)
    serving = [t.name for t in tallies if t.check == "FAILED"]
    row = Row(f"untyped exceptions out of the inputs to {len(tallies)} decoders", f"{inputs:,} inputs",
              f"{untyped:,} untyped; serving after: {'FAILED ' + ', '.join(serving) if serving else 'ok'}",
              untyped / inputs if inputs else 0.0)
    return Result("fuzz_decoders", (row,),
                  {f"{t.name} inputs/s": t.inputs / t.seconds for t in tallies if t.seconds})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=DEFAULT_N, help=f"inputs per decoder (default {DEFAULT_N:,})")
    parser.add_argument("--n-per", action="append", default=[], metavar="NAME=N", help="inputs for one decoder")
    parser.add_argument("--only", default="", help="comma-separated decoders (default: all): " + ", ".join(DECODERS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--save", type=Path, default=None, help="write the first input of each finding here")
    parser.add_argument("--by-family", action="store_true", help="also count the outcomes per input family")
    parser.add_argument("--traces", action="store_true", help="print the traceback of each finding")
    add_json_option(parser)
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.only.split(",") if n.strip()] or list(DECODERS)
    per = {}
    for item in args.n_per:
        name, _, value = item.partition("=")
        per[name] = int(value)
    unknown = [n for n in [*names, *per] if n not in DECODERS]
    if unknown:
        parser.error(f"unknown decoder(s) {unknown}; have {list(DECODERS)}")
    if args.save is not None:
        args.save.mkdir(parents=True, exist_ok=True)
    base = Path("/dev/shm") if Path("/dev/shm").is_dir() else None
    work = Path(tempfile.mkdtemp(prefix="fuzz-decoders-", dir=base))
    logging.getLogger("firmware_iface").setLevel(logging.CRITICAL)  # the emulators' own warnings, counted instead
    tallies = []
    try:
        for name in names:
            n = per.get(name, args.n)
            print(f"{name}: {n:,} inputs ...", file=sys.stderr, flush=True)
            tally = campaign(DECODERS[name](), n, args.seed, work, args.save)
            print(f"{name}: {tally.seconds:.1f} s, {tally.typed:,} typed, {tally.accepted:,} accepted, "
                  f"{tally.untyped:,} untyped", file=sys.stderr, flush=True)
            tallies.append(tally)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    report(tallies, args.by_family)
    write(args.json, result(tallies))
    if args.traces:
        for t in tallies:
            for f in [*t.findings.values(), *t.misplaced.values()]:
                print(f"\n--- {t.name}: {f.type} at {f.where}\n{f.trace}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
