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
import logging
import shutil
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench_result import add_json_option, write  # noqa: E402
from fuzz.campaign import DEFAULT_N, Decoder, campaign, report, result  # noqa: E402
from fuzz.cia402 import Cia402ClientFrames, Cia402ClientSdo, Cia402EmulatorFuzz  # noqa: E402
from fuzz.dynamixel import DxlEmulator, DxlInstruction, DxlSequences, DxlStatus  # noqa: E402
from fuzz.files import CalibrationFuzz, CheckpointFuzz, ConfigFuzz  # noqa: E402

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
