"""One segment of a session's recording: an MCAP file beside the run, the live server, or both.

A run writes DIR/session.mcap; each resume writes the next free session-N.mcap beside it
and never touches the ones before, so a session killed mid-chunk keeps what it flushed.
The writer is flushed at every checkpoint (`flush`): whatever a checkpoint accounts for
is on disk with it, and a kill -9 loses at most the ticks the resume repeats anyway.
"""

from __future__ import annotations

import functools
import itertools
import json
import logging
import math
import os
import re
import resource
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.channels import CompressedImageChannel, ImageAnnotationsChannel
from foxglove.mcap import MCAPWriteOptions

from hal.config_schema import ConfigError
from hal.types import CommandResult, Frame, JointState
from pointing.perception.percept import Sight
from pointing.record import codec, topics
from pointing.record.frames import FrameKeeper

FIRST = "session.mcap"
_NUMBERED = re.compile(r"session-(\d+)\.mcap")


def segments(directory: Path) -> list[tuple[int, Path]]:
    """The recording's files in the order they were written: session.mcap, session-2.mcap, ..."""
    found = [(1, directory / FIRST)] if (directory / FIRST).is_file() else []
    for path in directory.glob("session-*.mcap"):
        match = _NUMBERED.fullmatch(path.name)
        if match and int(match.group(1)) >= 2:
            found.append((int(match.group(1)), path))
    return sorted(found)


def next_segment(directory: Path) -> tuple[int, Path]:
    taken = {number for number, _ in segments(directory)}
    number = next(n for n in itertools.count(1) if n not in taken)
    return number, directory / (FIRST if number == 1 else f"session-{number}.mcap")


class SessionRecorder:
    """One foxglove context with its sinks. `tick` and `backend_time` are asked at each message."""

    def __init__(self, directory: Path | None, *, stride: int, quality: int, tick: Callable[[], int],
                 backend_time: Callable[[], float], live_port: int | None = None) -> None:
        self.tick = tick
        self.backend_time = backend_time
        _WriteFailures.watch()
        self.context = foxglove.Context()
        self.path: Path | None = None
        self.segment = 0
        # The server first: a port that cannot be had is refused before a recording is begun.
        self.server = None if live_port is None else _served(self.context, live_port)
        if directory is not None:
            self.segment, self.path = next_segment(directory)
        # Chunks of 256 KiB: a killed run loses at most the chunk being written since the last flush.
        self.writer = None if self.path is None else foxglove.open_mcap(
            self.path, context=self.context, writer_options=MCAPWriteOptions(chunk_size=256 << 10))
        self._seq = itertools.count()
        self._channels = {topic: foxglove.Channel(topic, schema=schema, context=self.context)
                          for topic, schema in topics.SCHEMAS.items()}
        # The trace's text straight to the channel's native log, which `Channel.log` ends in
        # for bytes (foxglove-sdk 0.30, pinned): its wrapper's checks cost as much as the write.
        joints = self._channels[topics.JOINTS]
        native = getattr(getattr(joints, "base", None), "log", None)
        self._log_joints: Callable[[bytes, int, None], None] = native or (
            lambda data, log_time, _sink: joints.log(data, log_time=log_time))
        self._last_requested: tuple[np.ndarray | None, str] = (None, "")
        self._last_held: tuple[tuple[tuple[str, float], ...] | None, str] = (None, "")
        self.frames = FrameKeeper(CompressedImageChannel(topics.IMAGE, context=self.context),
                                  ImageAnnotationsChannel(topics.ANNOTATIONS, context=self.context),
                                  stride=stride, quality=quality)

    @property
    def live_port(self) -> int | None:
        return None if self.server is None else self.server.port

    # --- what the decorators, the safety layer and the runner tell it ------------------------
    def call(self, topic: str, message: dict[str, Any]) -> None:
        self._log(topic, message, time.time_ns())

    def look(self, sight: Sight, frame: Frame) -> None:
        now = time.time_ns()
        kept = self.frames.offer(frame.image, sight.detections, now)
        self._log(topics.DETECTIONS, {"call": "look", "frame_sequence": int(frame.sequence),
                                      "frame_time_s": float(frame.timestamp), "image_kept": kept,
                                      **codec.detections_json(sight.detections)}, now)

    def trace(self, item: JointState | CommandResult) -> None:
        """The safety layer's observer: every read and every command of its move loop. Tens of
        thousands a run, so the JSON is written directly, in the schema's field order, rather
        than built as dicts and serialized: this is most of what recording costs."""
        if isinstance(item, JointState):
            body = f'"kind":"read","measured_deg":{_degrees(item.positions)},"held":{self._held(item.held)}'
        else:
            body = (f'"kind":"command","requested_deg":{self._requested(item.requested)},'
                    f'"commanded_deg":{_degrees(item.sent)},"limited":{"true" if item.clipped else "false"},'
                    f'"reasons":[{",".join([_text(r) for r in item.reasons]) if item.reasons else ""}]')
        stamp = f'"seq":{next(self._seq)},"tick":{int(self.tick())},"backend_time_s":{_number(self.backend_time())}'
        self._log_joints(f"{{{stamp},{body}}}".encode(), time.time_ns(), None)

    # A move's every command asks for the same goal (one array) and every read holds the same
    # joints where they are: each is written once and its text kept while it lasts.
    def _requested(self, requested: np.ndarray) -> str:
        if self._last_requested[0] is not requested:
            self._last_requested = (requested, _degrees(requested))
        return self._last_requested[1]

    def _held(self, held: dict[str, float]) -> str:
        key = tuple(held.items())
        if self._last_held[0] != key:
            self._last_held = (key, "{" + ",".join([f"{_text(k)}:{_number(v)}" for k, v in key]) + "}")
        return self._last_held[1]

    def learner(self, message: dict[str, Any]) -> None:
        self._log(topics.LEARNER, message, time.time_ns(), tick=message["tick"])

    def event(self, record: dict[str, Any]) -> None:
        self._log(topics.EVENTS, record, time.time_ns(), tick=record["tick"])

    def session(self, message: dict[str, Any]) -> None:
        self._log(topics.SESSION, {"segment": self.segment, **message}, time.time_ns())

    # --- its life ------------------------------------------------------------------------------
    def flush(self) -> None:
        """Everything logged so far on disk, frames included (at every checkpoint). Raises
        ConfigError naming the recording when it could not be written (a full disk, a
        file-size limit): the run stops there, its last checkpoint whole."""
        self.frames.drain()
        if self.writer is not None:
            try:
                self.writer.flush()
            except RuntimeError as exc:
                raise self._unwritable(str(exc)) from None
        self._check_written()

    def close(self) -> None:
        self.frames.close()
        try:
            if self.writer is not None:
                self.writer.close()
        except RuntimeError as exc:
            if _WriteFailures.first is None:  # a failure not yet reported; one that was, was said once
                raise self._unwritable(str(exc)) from None
        finally:
            if self.server is not None:
                self.server.stop()

    def _check_written(self) -> None:
        if _WriteFailures.first is not None:
            raise self._unwritable(_WriteFailures.first)

    def _unwritable(self, reason: str) -> ConfigError:
        # The writer's words vary (the OS's "File too large", Rust's "file too large (os error
        # 27)", or a later error of a thread that met it first): what the lab must do is the
        # same, so the cause is read off the file and the disk where the words do not say it.
        lowered = reason.lower()
        said = next((words for words, signs in (("File too large", ("file too large", "os error 27")),
                                                 ("No space left on device", ("no space left", "os error 28",
                                                                              "storage full")))
                     if any(sign in lowered for sign in signs)), None) or _limit_met(self.path) or reason[-120:]
        return ConfigError(str(self.path), "", f"cannot be written ({said}); make room or raise the file-size "
                           "limit, then `pointing run --resume` the run: it goes on from its last checkpoint")

    def _log(self, topic: str, message: dict[str, Any], log_time: int, tick: int | None = None) -> None:
        if _WriteFailures.first is not None:
            self._check_written()
        stamp = {"seq": next(self._seq), "tick": self.tick() if tick is None else tick,
                 "backend_time_s": self.backend_time()}
        self._channels[topic].log({**stamp, **message}, log_time=log_time)


def _limit_met(path: Path | None) -> str | None:
    """Which limit a file at `path` has met, if one: the process's file-size limit (within a
    chunk of it) or a disk with no room left; None when neither explains a failed write."""
    if path is None:
        return None
    try:
        size = path.stat().st_size
        disk = os.statvfs(path.parent)
    except OSError:
        return None
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    if soft != resource.RLIM_INFINITY and size + (1 << 20) >= soft:
        return "File too large"
    if disk.f_bavail * disk.f_frsize < (1 << 20):
        return "No space left on device"
    return None


def _number(value: float) -> str:
    """A JSON number (repr round-trips a float); a non-finite one, which JSON has not, as null."""
    x = float(value)
    return repr(x) if math.isfinite(x) else "null"


def _degrees(radians: np.ndarray) -> str:
    # `_number` inlined (a few hundred thousand numbers a run): x - x is 0.0 only when x is finite.
    return "[" + ",".join([repr(x) if (x := round(math.degrees(v), 4)) - x == 0.0 else "null"
                           for v in radians.tolist()]) + "]"


@functools.lru_cache(maxsize=1024)
def _text(value: str) -> str:
    # Joint names and limit reasons repeat in every message of the trace: quoted once each.
    return json.dumps(str(value))


class _WriteFailures(logging.Filter):
    """Once the MCAP file fails (a full disk, a file-size limit), foxglove's writer logs a line
    for every message it can no longer write: thousands before the next flush. The first is
    kept for the recorder to raise as one error naming the file; every such line is dropped."""

    first: str | None = None
    LOGGERS = ("foxglove.log_sink_set", "foxglove")

    @classmethod
    def watch(cls) -> None:
        """Start a session's watch: no failure yet, the filter on foxglove's loggers (once)."""
        cls.first = None
        for name in cls.LOGGERS:
            logger = logging.getLogger(name)
            if not any(isinstance(f, cls) for f in logger.filters):
                logger.addFilter(cls())

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        if "error logging message" not in text:
            return True
        if _WriteFailures.first is None:
            _WriteFailures.first = text
        return False


def _served(context: foxglove.Context, port: int) -> Any:
    """foxglove's WebSocket server on 127.0.0.1:`port`; a port that is taken is the flag's
    fault (ConfigError naming --live-port), not an internal error."""
    try:
        return foxglove.start_server(name="pointing", host="127.0.0.1", port=port, context=context)
    except RuntimeError as exc:
        raise ConfigError("--live-port", str(port), f"cannot be served on 127.0.0.1 ({exc}); pick another "
                          "port, or 0 for any free one") from None
