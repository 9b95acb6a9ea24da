"""A session's recording read back: every segment, a killed one up to its last whole chunk.
Only our JSON topics are decoded; images are counted.

The file is read once, front to back, record by record, with the mcap package's own record
parsers, every record held to the bytes the file has: a length that runs past the end of
the file is a cut (a killed run) in a file without its closing magic, corruption in one with
it, and never a reason to read on. Every chunk is decompressed to at most the size it
declares and checked against its CRC, and so are the data section and the summary (the
writer fills in all three), so that a changed byte is refused naming where it is instead
of being read as data. Whatever is wrong is a ConfigError naming the file.
"""

from __future__ import annotations

import io
import json
import os
import stat
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import lz4.frame  # type: ignore[import-untyped]  # the mcap package's own lz4 dependency
import zstandard  # the mcap package's own zstd dependency
from mcap import records as rec
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode

from hal.config_schema import ConfigError
from pointing.record import topics
from pointing.record.session import FIRST, segments

_DECODED = frozenset(topics.SCHEMAS)
MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = 9  # opcode (1) and length (8)
_FOOTER_BODY = 20  # summary_start (8), summary_offset_start (8), summary_crc (4)
_CHUNK_FIXED = 40  # a chunk's fields but its compression's name and its data
_MESSAGE_FIXED = 22  # channel id (2), sequence (4), log and publish time (8 + 8)
_PIECE = 1 << 20
# The writer (mcap-rust, under the foxglove SDK) streams a chunk out under this length and
# writes its real lengths over it when the chunk is done: a killed run's last chunk has it.
_BEING_WRITTEN = (1 << 64) - 1
# zstd and lz4 expand at most about 32000:1 and 255:1; our chunks of JSON and JPEG about 7:1.
# A declared size beyond this is a changed byte, and is refused before anything is allocated.
_MOST_EXPANSION = 1024
_EXPANSION_SLACK = 1 << 20

# What the data and summary sections hold besides what is read for its content, each parsed
# only so that a record that does not parse is refused.
_DATA_RECORDS: dict[int, Callable[[ReadDataStream], Any]] = {
    Opcode.MESSAGE_INDEX: rec.MessageIndex.read, Opcode.ATTACHMENT: rec.Attachment.read,
    Opcode.METADATA: rec.Metadata.read,
}
_SUMMARY_RECORDS: dict[int, Callable[[ReadDataStream], Any]] = {
    Opcode.SCHEMA: rec.Schema.read, Opcode.CHANNEL: rec.Channel.read, Opcode.CHUNK_INDEX: rec.ChunkIndex.read,
    Opcode.ATTACHMENT_INDEX: rec.AttachmentIndex.read, Opcode.METADATA_INDEX: rec.MetadataIndex.read,
    Opcode.STATISTICS: rec.Statistics.read, Opcode.SUMMARY_OFFSET: rec.SummaryOffset.read,
}
_PRIVATE = 0x80  # opcodes from here on are a writer's own: the MCAP spec has readers skip them

_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (a named pipe)"),
          (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


@dataclass
class Segment:
    number: int
    path: Path
    session: dict[str, Any]  # its /session message
    messages: list[tuple[str, dict[str, Any]]] = field(default_factory=list)  # (topic, message), as written
    counts: dict[str, int] = field(default_factory=dict)  # messages per topic, images too
    truncated: bool = False  # cut short without its footer (a killed run): read up to its last whole chunk
    cut: str = ""  # where it ended, when truncated: "cut inside its chunk at byte N", ...

    @property
    def start_tick(self) -> int:
        return int(self.session["start_tick"])

    @property
    def note(self) -> str:
        """What a truncated segment's reader was given; empty for a whole one."""
        return f"{self.cut}; read up to its last whole chunk" if self.truncated else ""


def read_session(directory: Path) -> list[Segment]:
    """Every segment of DIR's recording in order. Raises ConfigError naming the file when
    the first is missing, when one is not a regular file (never opening a FIFO), and when
    one is not a recording or is corrupt; a segment cut short (no footer) is read up to its
    last whole chunk and marked `truncated`."""
    first = directory / FIRST
    if _exists(first):
        _regular(first)  # `segments` passes over a session.mcap that is no file: it is not "missing"
    found = segments(directory)
    if not found:
        raise ConfigError(str(first), "", "missing: this run kept no recording ([record] enabled = "
                                          "false, or a build before recording)")
    return [_segment(number, path) for number, path in found]


def _exists(path: Path) -> bool:
    try:
        os.stat(path)
    except FileNotFoundError:
        return False  # a dangling symbolic link too: nothing is there to read
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot be read ({exc.strerror or exc})") from None
    return True


def _regular(path: Path) -> int:
    """PATH's size. Raises ConfigError naming it when it is not a regular file (asked
    without opening it: opening a FIFO waits for a writer)."""
    try:
        mode = os.stat(path)
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot be read ({exc.strerror or exc})") from None
    _refuse_unless_regular(path, mode.st_mode)
    return mode.st_size


def _refuse_unless_regular(path: Path, mode: int) -> None:
    if stat.S_ISREG(mode):
        return
    kind = next((name for test, name in _KINDS if test(mode)), "not a regular file")
    raise ConfigError(str(path), "", f"is {kind}, not a recording")


def _open(path: Path) -> tuple[IO[bytes], int]:
    """PATH for reading and its size; ConfigError unless it is a regular file."""
    _regular(path)
    try:
        # Non-blocking, in case a FIFO took the file's place since it was asked about.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot be read ({exc.strerror or exc})") from None
    try:
        mode = os.fstat(fd)
        _refuse_unless_regular(path, mode.st_mode)
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, "rb"), mode.st_size


def _segment(number: int, path: Path) -> Segment:
    source = str(path)
    segment = Segment(number, path, {})
    handle, size = _open(path)
    with handle:
        for topic, data in _Scan(handle, size, source, segment).messages():
            segment.counts[topic] = segment.counts.get(topic, 0) + 1
            if topic not in _DECODED:
                continue
            try:
                message = json.loads(data)
            except (json.JSONDecodeError, UnicodeDecodeError, RecursionError) as exc:
                raise ConfigError(source, topic, f"holds a message that is not JSON ({type(exc).__name__}: "
                                                 f"{exc})") from None
            if not isinstance(message, dict):
                raise ConfigError(source, topic, "holds a message that is not a JSON object")
            if topic == topics.SESSION and not segment.session:
                segment.session = message
            segment.messages.append((topic, message))
    if not segment.session or not isinstance(segment.session.get("start_tick"), int):
        raise ConfigError(source, topics.SESSION, "missing or without start_tick: not a pointing session"
                          + (f" ({segment.cut})" if segment.truncated else ""))
    return segment


class _Corrupt(Exception):
    """What is wrong with one record; the scan says which record and where."""


class _Body(io.BytesIO):
    """One record's bytes for the mcap package's parsers, which trust the lengths they read:
    a field that runs past the record is corruption, not a short read."""

    def __init__(self, data: bytes) -> None:
        super().__init__(data)
        self._length = len(data)

    def read(self, size: int | None = -1, /) -> bytes:
        if size is None or size < 0 or self.tell() + size > self._length:
            raise _Corrupt(f"a field of {size} bytes runs past the end of its record")
        return super().read(size)


def _parse(parser: Callable[[ReadDataStream], Any], body: bytes) -> Any:
    try:
        return parser(ReadDataStream(_Body(body)))
    except McapError as exc:
        raise _Corrupt(str(exc) or type(exc).__name__) from None
    except UnicodeDecodeError as exc:
        raise _Corrupt(f"a name that is not UTF-8 ({exc})") from None


def _name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return "record"


class _Scan:
    """One pass over an open recording of SIZE bytes, the segment told where it was cut."""

    def __init__(self, handle: IO[bytes], size: int, source: str, segment: Segment) -> None:
        self.handle, self.size, self.source, self.segment = handle, size, source, segment
        self.at = 0
        self.crc = 0  # of every byte read so far: the data section's CRC is of its bytes from the first
        self.summary_crc: int | None = None  # of the bytes from the summary's start, once there
        self.summary_at = 0  # where the summary begins, once there
        self.closed = False  # it ends in the closing magic: a record that runs past its end is corruption
        self.channels: dict[int, str] = {}
        self._zeros: int | None = None  # where the zeros at its end begin, once asked

    def corrupt(self, what: str, start: int, why: str) -> ConfigError:
        return ConfigError(self.source, "", f"{what} at byte {start}: corrupt ({why})")

    def take(self, n: int) -> bytes:
        data = self.handle.read(n)
        if len(data) != n:
            raise ConfigError(self.source, "", f"changed while it was read: it ends at byte {self.at + len(data)}, "
                                               f"not at byte {self.size}")
        self.at += n
        self.crc = zlib.crc32(data, self.crc)
        if self.summary_crc is not None:
            self.summary_crc = zlib.crc32(data, self.summary_crc)
        return data

    def cut(self, where: str) -> None:
        self.segment.truncated, self.segment.cut = True, where

    def messages(self) -> Iterator[tuple[str, bytes]]:
        """Every message in the order written. Raises ConfigError naming the file and the
        record when it is not an MCAP file or is corrupt; a file cut short is read up to its
        last whole record and the segment told where it was cut."""
        self.start()
        phase = "header"  # then "data", then "summary"
        while True:
            start, crc_before, summary_before = self.at, self.crc, self.summary_crc
            end = self.size - len(MAGIC) if self.closed else self.size
            if end - start < _RECORD_HEAD:
                if self.closed:
                    raise self.corrupt("record", start, f"no footer before the closing magic at byte {end}")
                self.cut({"header": "cut inside its header", "summary": "cut inside its summary"}.get(
                    phase, f"cut at byte {start}, after a whole record" if start == self.size
                    else f"cut inside the record at byte {start}"))
                return
            opcode, length = struct.unpack("<BQ", self.take(_RECORD_HEAD))
            name = _name(opcode)
            if name == "record" and opcode < _PRIVATE:
                if not self.closed and self.zeros_from() <= start:
                    self.cut(f"zeros from byte {self.zeros_from()} to its end, never written")
                    return
                raise self.corrupt("record", start, f"opcode 0x{opcode:02x} is no MCAP record's")
            if phase == "header" and opcode != Opcode.HEADER:
                raise self.corrupt("record", start, f"opcode 0x{opcode:02x} where the header must be: "
                                                    f"not an MCAP file")
            if length > end - self.at:
                self.overrun(phase, opcode, start, length, end)
                return
            try:
                body = self.take(length)
                if opcode == Opcode.FOOTER:
                    self.footer(phase, start, body, summary_before)
                    return
                if phase == "header":
                    _parse_at(self, rec.Header.read, body, name, start)
                    phase = "data"
                elif phase == "data":
                    if opcode == Opcode.DATA_END:
                        self.data_end(start, body, crc_before)
                        phase, self.summary_crc, self.summary_at = "summary", 0, self.at
                    else:
                        yield from self.data_record(opcode, name, start, body)
                elif opcode in _SUMMARY_RECORDS:
                    _parse_at(self, _SUMMARY_RECORDS[opcode], body, name, start)
                elif opcode < _PRIVATE:
                    raise self.corrupt(name, start, "in the summary, after the data section's end")
            except ConfigError:
                if self.closed or self.zeros_from() >= self.at:
                    raise
                self.cut(f"zeros from byte {self.zeros_from()} to its end, never written")
                return  # the record the zeros begin in was never written whole

    def start(self) -> None:
        if self.size == 0:
            raise ConfigError(self.source, "", "is empty (0 bytes): not an MCAP file")
        head = self.take(min(len(MAGIC), self.size))
        if head != MAGIC[:len(head)]:
            raise ConfigError(self.source, "", "not an MCAP file (bad magic)")
        if len(head) < len(MAGIC):
            raise ConfigError(self.source, "", f"cut inside its magic, at byte {self.size}: it holds no record")
        if self.size >= 2 * len(MAGIC):
            self.handle.seek(self.size - len(MAGIC))
            self.closed = self.handle.read(len(MAGIC)) == MAGIC
            self.handle.seek(len(MAGIC))

    def zeros_from(self) -> int:
        """Where the zeros the file ends in begin (its size if it ends in none): a machine that
        crashed can leave the end of a file as zeros, the data never written. Leaves the file
        where it was; asked at most once, reading back no further than the zeros go."""
        if self._zeros is None:
            back, self._zeros = self.handle.tell(), self.size
            while self._zeros > 0:
                piece_at = max(0, self._zeros - _PIECE)
                self.handle.seek(piece_at)
                piece = self.handle.read(self._zeros - piece_at)
                kept = len(piece.rstrip(b"\0"))
                self._zeros = piece_at + kept
                if kept:
                    break
            self.handle.seek(back)
        return self._zeros

    def overrun(self, phase: str, opcode: int, start: int, length: int, end: int) -> None:
        """A record of LENGTH that runs past END: the cut of a killed run, or corruption."""
        name = _name(opcode)
        if self.closed:
            raise self.corrupt(name, start, f"its {length} bytes run past byte {end}, where its closing magic is")
        if opcode == Opcode.CHUNK and length != _BEING_WRITTEN:
            # A chunk whose length was written is whole: what of it got to the disk must agree with it.
            head = self.take(min(end - self.at, _CHUNK_FIXED + 64))
            if len(head) >= 32:
                named = struct.unpack_from("<I", head, 28)[0]
                if len(head) >= 32 + named + 8:
                    data = struct.unpack_from("<Q", head, 32 + named)[0]
                    if _CHUNK_FIXED + named + data != length:
                        raise self.corrupt(name, start, f"a record of {length} bytes that declares {data} bytes of "
                                                        f"data after a {named}-byte compression name")
        where = {"summary": "cut inside its summary", "header": "cut inside its header"}.get(phase)
        if opcode == Opcode.FOOTER:
            where = "cut inside its footer"
        self.cut(where or f"cut inside its {name} at byte {start}")

    def data_record(self, opcode: int, name: str, start: int, body: bytes) -> Iterator[tuple[str, bytes]]:
        if opcode == Opcode.CHUNK:
            try:
                yield from self.chunk(body)
            except _Corrupt as exc:
                raise self.corrupt(name, start, str(exc)) from None
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
            try:
                yield from self.unchunked(opcode, body)
            except _Corrupt as exc:
                raise self.corrupt(name, start, str(exc)) from None
        elif opcode in _DATA_RECORDS:
            _parse_at(self, _DATA_RECORDS[opcode], body, name, start)
        elif opcode < _PRIVATE:
            raise self.corrupt(name, start, "in the data section, where it has no place")

    def chunk(self, body: bytes) -> Iterator[tuple[str, bytes]]:
        if len(body) < _CHUNK_FIXED:
            raise _Corrupt(f"a record of {len(body)} bytes, shorter than a chunk's fields")
        _start, _end, size, crc, named = struct.unpack_from("<QQQII", body)
        if len(body) < _CHUNK_FIXED + named:
            raise _Corrupt(f"a {named}-byte compression name in a record of {len(body)} bytes")
        try:
            compression = body[32:32 + named].decode()
        except UnicodeDecodeError:
            raise _Corrupt(f"a compression name that is not UTF-8: {body[32:32 + named]!r}") from None
        (length,) = struct.unpack_from("<Q", body, 32 + named)
        data = memoryview(body)[_CHUNK_FIXED + named:]
        if length != len(data):
            raise _Corrupt(f"declares {length} bytes of data, its record holds {len(data)}")
        # Its messages only once all of it has been read: a chunk is kept whole or not at all.
        yield from list(self.records(_decompressed(compression, data, size, crc)))

    def records(self, data: bytes) -> Iterator[tuple[str, bytes]]:
        """The schemas, channels and messages of a chunk's uncompressed DATA."""
        at = 0
        while at < len(data):
            if len(data) - at < _RECORD_HEAD:
                raise _Corrupt(f"{len(data) - at} bytes at its end, less than a record")
            opcode, length = struct.unpack_from("<BQ", data, at)
            if length > len(data) - at - _RECORD_HEAD:
                raise _Corrupt(f"a record at byte {at} of its data runs {length} bytes, past its end")
            body = data[at + _RECORD_HEAD:at + _RECORD_HEAD + length]
            if opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
                yield from self.unchunked(opcode, body)
            elif opcode < _PRIVATE:
                raise _Corrupt(f"opcode 0x{opcode:02x} at byte {at} of its data, where only schemas, channels "
                               f"and messages belong")
            at += _RECORD_HEAD + length

    def unchunked(self, opcode: int, body: bytes) -> Iterator[tuple[str, bytes]]:
        if opcode == Opcode.SCHEMA:
            _parse(rec.Schema.read, body)
        elif opcode == Opcode.CHANNEL:
            channel = _parse(rec.Channel.read, body)
            self.channels[channel.id] = channel.topic
        else:
            if len(body) < _MESSAGE_FIXED:
                raise _Corrupt(f"a message of {len(body)} bytes, shorter than a message's fields")
            (channel_id,) = struct.unpack_from("<H", body)
            topic = self.channels.get(channel_id)
            if topic is None:
                raise _Corrupt(f"a message on channel {channel_id}, which no channel record declared")
            yield topic, body[_MESSAGE_FIXED:]

    def data_end(self, start: int, body: bytes, crc_before: int) -> None:
        if len(body) < 4:
            raise self.corrupt("data end", start, f"a record of {len(body)} bytes, shorter than its CRC")
        (declared,) = struct.unpack_from("<I", body)
        if declared and declared != crc_before:
            raise self.corrupt("data section", 0, f"its CRC over bytes 0 to {start} is {crc_before:#010x}, "
                                                  f"its data end declares {declared:#010x}")

    def footer(self, phase: str, start: int, body: bytes, summary_before: int | None) -> None:
        if phase != "summary" or summary_before is None:
            raise self.corrupt("footer", start, "before the data section's end")
        if len(body) < _FOOTER_BODY:
            raise self.corrupt("footer", start, f"a record of {len(body)} bytes, shorter than a footer's fields")
        summary_start, offsets_start, declared = struct.unpack_from("<QQI", body)
        if summary_start not in (0, self.summary_at) or (
                offsets_start and not self.summary_at <= offsets_start <= start):
            raise self.corrupt("footer", start, f"its summary at byte {summary_start} and summary offsets at byte "
                                                f"{offsets_start}, where the summary is at byte {self.summary_at}")
        # Its CRC is of the summary and of the footer up to the CRC itself.
        crc = zlib.crc32(body[:16], zlib.crc32(struct.pack("<BQ", Opcode.FOOTER, len(body)), summary_before))
        if declared and crc != declared:
            raise self.corrupt("summary", self.summary_at, f"its CRC is {crc:#010x}, its footer declares "
                                                           f"{declared:#010x}")
        left = self.size - self.at
        tail = self.take(min(left, len(MAGIC)))
        if tail != MAGIC[:len(tail)]:
            raise self.corrupt("closing magic", start + _RECORD_HEAD + len(body), "bad magic")
        if len(tail) < len(MAGIC):
            self.cut("cut inside its closing magic")
        elif self.at != self.size:
            raise self.corrupt("closing magic", self.at - len(MAGIC), f"{self.size - self.at} bytes after it")


def _parse_at(scan: _Scan, parser: Callable[[ReadDataStream], Any], body: bytes, name: str, start: int) -> Any:
    try:
        return _parse(parser, body)
    except _Corrupt as exc:
        raise scan.corrupt(name, start, str(exc)) from None


def _decompressed(compression: str, data: memoryview, size: int, crc: int) -> bytes:
    """A chunk's DATA, which declares SIZE bytes uncompressed and their CRC. Raises _Corrupt
    naming the decompressor's complaint, or what does not match."""
    if size > _MOST_EXPANSION * len(data) + _EXPANSION_SLACK:
        raise _Corrupt(f"declares {size} bytes uncompressed from {len(data)}: more than any compression gives")
    if compression == "":
        out = bytes(data)
    elif compression == "zstd":
        try:
            reader = zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=False)
            pieces = bytearray()
            while len(pieces) <= size and (piece := reader.read(min(_PIECE, size + 1 - len(pieces)))):
                pieces += piece
        except zstandard.ZstdError as exc:
            raise _Corrupt(f"zstd: {exc}") from None
        out = bytes(pieces)
    elif compression == "lz4":
        try:
            out = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
        except RuntimeError as exc:  # what the lz4 package raises for a damaged frame
            raise _Corrupt(f"lz4: {exc}") from None
    else:
        raise _Corrupt(f"compression {compression!r}, none of MCAP's")
    if len(out) > size:
        raise _Corrupt(f"more bytes uncompressed than the {size} it declares")
    if len(out) < size:
        raise _Corrupt(f"{len(out)} bytes uncompressed where it declares {size}")
    if crc and zlib.crc32(out) != crc:
        raise _Corrupt(f"crc validation failed, expected: {crc:#010x}, calculated: {zlib.crc32(out):#010x}")
    return out
