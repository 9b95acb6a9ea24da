"""A run directory: the resolved config, the event log, checkpoints, metrics and figures."""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from pathlib import Path
from typing import Any

import tomli_w

from hal.config_schema import ConfigError
from hal.files import atomic_write_bytes, atomic_write_json, atomic_write_text
from pointing.setup.config import Config, as_dict, load


def deleted(path: Path) -> ConfigError:
    """The error of a run directory deleted while the run wrote it."""
    return ConfigError(str(path), "", "was deleted while the run was writing it; the run stops, with nothing "
                       "left to keep")


class RunDirectory:
    CONFIG = "config.toml"
    METRICS = "metrics.json"
    EVENTS = "events.jsonl"
    CHECKPOINT = "checkpoint.npz"
    CALIBRATION = "calibration.toml"
    FIGURES = "figures"
    WRITER = ".writer"  # who holds the lock, while it is held

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._events: Any = None
        self._lock: int | None = None

    @staticmethod
    def check_new(path: Path, flag: str = "--out") -> None:
        """Refuse, before anything starts, a place a new run cannot be written to."""
        text = str(path)
        if not text.strip() or Path(path) in (Path("."), Path("/")):
            raise ConfigError(flag, repr(text), "must name a directory for the run (not empty, not . or /)")
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise ConfigError(flag, text, "is a file; a run directory is needed")
        existing = next((p for p in (path, *path.parents) if p.exists()), Path("."))
        if not existing.is_dir() or not os.access(existing, os.W_OK | os.X_OK):
            raise ConfigError(flag, text, f"cannot be written: {existing} is not a writable directory")

    # --- one writer per run ------------------------------------------------------------------
    def acquire(self, flag: str) -> None:
        """Hold an OS advisory lock on the run directory itself for the life of this process:
        a second writer (a second `run --resume` of the same run) is refused, naming the
        holder. The lock goes with the process, so a killed run leaves nothing to clean up; a
        refused writer leaves nothing at all (the holder's name is a file only while held)."""
        fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            try:
                holder = self.file(self.WRITER).read_text(errors="replace").strip()
            except OSError:
                holder = ""
            raise ConfigError(str(self.path), flag, f"is being written by {holder or 'another process'}; "
                              "wait for it to end, or stop it first") from None
        self._lock = fd
        atomic_write_text(self.file(self.WRITER), f"pid {os.getpid()} on {socket.gethostname()} since "
                                                  f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n")

    def release(self) -> None:
        if self._lock is not None:
            self.file(self.WRITER).unlink(missing_ok=True)
            os.close(self._lock)  # closing the descriptor drops the lock
            self._lock = None

    def file(self, name: str) -> Path:
        return self.path / name

    @property
    def checkpoint(self) -> Path:
        return self.file(self.CHECKPOINT)

    @property
    def figures(self) -> Path:
        return self.file(self.FIGURES)

    def create(self, config: Config, calibration: Path | None = None) -> None:
        """A new run: refuse to write into a directory that already holds one. A copy of the
        calibration file goes beside the config, so a resume uses the very same one."""
        self.path.mkdir(parents=True, exist_ok=True)
        self.acquire("--out")
        if self.checkpoint.exists() or self.file(self.METRICS).exists():
            self.release()
            raise ConfigError(str(self.path), "--out",
                              "already holds a run; pick another --out, or continue it with --resume")
        if self.file(self.CONFIG).exists():
            self._clear_abandoned()
        header = "# The resolved configuration of this run, as it was used.\n"
        atomic_write_text(self.file(self.CONFIG), header + tomli_w.dumps(as_dict(config)))
        if calibration is not None:
            atomic_write_bytes(self.file(self.CALIBRATION), Path(calibration).read_bytes())
        self.file(self.EVENTS).write_text("")

    # What a start leaves before its first checkpoint: no learning, nothing to resume.
    ABANDONED = (CONFIG, EVENTS, CALIBRATION, "view.jpg", "session*.mcap", ".*.tmp")

    def _clear_abandoned(self) -> None:
        """A run that failed or was killed before its first checkpoint (a busy live port, a
        kill in the first write) learned nothing and cannot be resumed: its files go, so the
        directory is a new run's again instead of neither a run nor free."""
        for pattern in self.ABANDONED:
            for path in self.path.glob(pattern):
                path.unlink(missing_ok=True)

    def load_config(self) -> Config:
        path = self.file(self.CONFIG)
        if not path.is_file():
            raise ConfigError(str(self.path), "--resume", "not a run directory (no config.toml)")
        return load(path, recorded=True)

    def calibration(self) -> Path | None:
        """The run's own copy of the calibration it was started with, if any."""
        path = self.file(self.CALIBRATION)
        return path if path.is_file() else None

    def finished_metrics(self) -> dict[str, Any] | None:
        """The run's metrics.json once it finished; None while there is none. A file that is
        there but not metrics (binary, not an object, NaN) is refused, naming it."""
        path = self.file(self.METRICS)
        if not path.is_file():
            return None
        source = str(path)
        if path.stat().st_size > 64 << 20:
            raise ConfigError(source, "", "is far larger than any metrics.json; not a run's metrics")
        try:
            data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
        except (UnicodeDecodeError, json.JSONDecodeError, RecursionError, ValueError) as exc:
            raise ConfigError(source, "", f"is not a run's metrics (not JSON text: {type(exc).__name__})") from None
        if not isinstance(data, dict) or not isinstance(data.get("finished", True), bool):
            raise ConfigError(source, "", f"is not a run's metrics (a JSON {type(data).__name__}, "
                                          "expected an object)")
        return data

    def write_metrics(self, metrics: dict[str, Any]) -> None:
        self.check_here()
        atomic_write_json(self.file(self.METRICS), metrics, make_parent=False)

    def check_here(self) -> None:
        """Refuse to write into a run directory deleted while this process holds it (a write
        would make a new, empty one at the same path and call it the run). Raises ConfigError
        naming it."""
        if self._lock is not None and os.fstat(self._lock).st_nlink == 0:
            raise deleted(self.path)

    # --- the event log: append-only JSON lines, cut back to the checkpoint on resume ---------
    def check_events(self, offset: int) -> None:
        """Refuse an event log that does not hold what a checkpoint says it accounts for: its
        first `offset` bytes must be whole lines, each a JSON object. Nothing is changed."""
        path = self.file(self.EVENTS)
        source = str(path)
        if not path.is_file():
            raise ConfigError(source, "", f"missing; the checkpoint accounts for its first {offset} bytes")
        size = path.stat().st_size
        if size < offset:
            raise ConfigError(source, "", f"holds {size} bytes, fewer than the {offset} the checkpoint accounts "
                                          "for; the log was cut or replaced, so the run cannot be resumed")
        with open(path, "rb") as handle:
            head = handle.read(offset)
        if head and not head.endswith(b"\n"):
            raise ConfigError(source, "", f"byte {offset}, where the checkpoint's part of the log ends, is not "
                                          "the end of a line; the log was changed after it was written")
        for number, line in enumerate(head.split(b"\n")[:-1], 1):
            try:
                record = json.loads(line.decode("utf-8"), parse_constant=_no_constant)
            except (UnicodeDecodeError, ValueError, RecursionError):
                record = None
            if not isinstance(record, dict):
                raise ConfigError(source, f"line {number}", "is not a JSON object, in the part of the log the "
                                                            "checkpoint accounts for; the log is corrupt")

    def open_events(self, truncate_to: int | None = None) -> None:
        path = self.file(self.EVENTS)
        if truncate_to is not None:
            with open(path, "r+b") as handle:
                handle.truncate(truncate_to)
        self._events = open(path, "ab")  # noqa: SIM115 - held open for the run, closed in close()

    def event(self, record: dict[str, Any]) -> None:
        assert self._events is not None
        self._events.write((json.dumps(record, sort_keys=True) + "\n").encode())

    def events_offset(self, sync: bool = True) -> int:
        """Bytes of the log so far, flushed to the file and (`sync`) on disk: what a checkpoint
        accounts for. Without `sync`, `sync_events()` must follow before the checkpoint is written."""
        assert self._events is not None
        self._events.flush()
        if sync:
            self.sync_events()
        return self._events.tell()

    def sync_events(self) -> None:
        """Everything flushed to the log so far on disk (safe from another thread than the one
        that logs: what was flushed before the call is synced, whatever is written meanwhile).
        Raises OSError."""
        assert self._events is not None
        os.fsync(self._events.fileno())

    def events_position(self) -> int:
        """Bytes of the log so far, written or still buffered; nothing is flushed (cheap)."""
        assert self._events is not None
        return self._events.tell()

    def rewind_events(self, offset: int) -> None:
        """Drop what was logged after `offset` (a position `events_position` gave), as a
        resume would: the part of a tick that a checkpoint of its start undoes."""
        assert self._events is not None
        self._events.flush()
        os.ftruncate(self._events.fileno(), offset)
        self._events.seek(0, os.SEEK_END)

    def close(self) -> None:
        if self._events is not None:
            self._events.close()
            self._events = None
        self.release()


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows")
