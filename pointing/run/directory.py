"""A run directory: the resolved config, the event log, checkpoints, metrics and figures."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import tomli_w

from hal.config_schema import ConfigError
from hal.files import atomic_write_bytes, atomic_write_json, atomic_write_text
from pointing.setup.config import Config, as_dict, load


class RunDirectory:
    CONFIG = "config.toml"
    METRICS = "metrics.json"
    EVENTS = "events.jsonl"
    CHECKPOINT = "checkpoint.npz"
    CALIBRATION = "calibration.toml"
    FIGURES = "figures"

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._events = None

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
        if self.file(self.CONFIG).exists() or self.checkpoint.exists():
            raise ConfigError(str(self.path), "--out",
                              "already holds a run; pick another --out, or continue it with --resume")
        self.path.mkdir(parents=True, exist_ok=True)
        header = "# The resolved configuration of this run, as it was used.\n"
        atomic_write_text(self.file(self.CONFIG), header + tomli_w.dumps(as_dict(config)))
        if calibration is not None:
            atomic_write_bytes(self.file(self.CALIBRATION), Path(calibration).read_bytes())
        self.file(self.EVENTS).write_text("")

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
        path = self.file(self.METRICS)
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError:
            return None

    def write_metrics(self, metrics: dict[str, Any]) -> None:
        atomic_write_json(self.file(self.METRICS), metrics)

    # --- the event log: append-only JSON lines, cut back to the checkpoint on resume ---------
    def open_events(self, truncate_to: int | None = None) -> None:
        path = self.file(self.EVENTS)
        if truncate_to is not None:
            with open(path, "r+b") as handle:
                handle.truncate(truncate_to)
        self._events = open(path, "ab")

    def event(self, record: dict[str, Any]) -> None:
        assert self._events is not None
        self._events.write((json.dumps(record, sort_keys=True) + "\n").encode())

    def events_offset(self) -> int:
        assert self._events is not None
        self._events.flush()
        os.fsync(self._events.fileno())
        return self._events.tell()

    def close(self) -> None:
        if self._events is not None:
            self._events.close()
            self._events = None
