"""The fuzz campaign's own machinery: inputs, findings and their tally, the loop that
feeds a decoder, byte mutations every decoder shares, and the report."""

from __future__ import annotations

import random
import re
import time
import traceback
import zlib
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench_result import Result, Row

ROOT = Path(__file__).resolve().parents[2]

DEFAULT_N = 100_000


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
    # The campaign's own frames (its entry and its modules) are not the code under test.
    campaign = name.endswith("fuzz_decoders.py") or "/benchmarks/fuzz/" in name
    return name.startswith(str(ROOT)) and "/.venv/" not in name and not campaign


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


def extreme(rng: random.Random, size: int) -> int:
    """An unsigned value of `size` bytes: a bound, a sign edge, or random."""
    bits = 8 * size
    return rng.choice((0, 1, (1 << bits) - 1, (1 << (bits - 1)) - 1, 1 << (bits - 1),
                       (1 << bits) - 2, rng.getrandbits(bits), rng.randint(0, 4095))) & ((1 << bits) - 1)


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


