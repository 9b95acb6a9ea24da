"""Checkpoints: one .npz, written atomically, read without pickle, refused when it does not fit.

The arrays of the sensorimotor map sit beside one JSON document (the run state, the
excitation history, the Q table, the random generator, the world's snapshot). A checkpoint
names the config it was made with; resuming under another config is refused.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hal.config_schema import ConfigError
from pointing.learner.mran import read_npz, write_npz

FORMAT = "pointing.checkpoint"
VERSION = 1
MAP_PREFIX = "map."


@dataclass
class Checkpoint:
    config_hash: str
    meta: dict[str, Any]
    map_arrays: dict[str, np.ndarray]


def write(path: Path, checkpoint: Checkpoint) -> None:
    document = {"format": FORMAT, "version": VERSION, "config_hash": checkpoint.config_hash, **checkpoint.meta}
    arrays = {MAP_PREFIX + k: v for k, v in checkpoint.map_arrays.items()}
    arrays["meta"] = np.array(json.dumps(document, sort_keys=True))
    write_npz(path, arrays)


def read(path: Path, expected_config_hash: str | None = None) -> Checkpoint:
    source = str(path)
    if not Path(path).is_file():
        raise ConfigError(source, "", "no checkpoint here (the run never reached its first checkpoint)")
    try:
        arrays = read_npz(path)
    except ValueError as exc:
        raise ConfigError(source, "", f"checkpoint refused: {exc}") from None
    if "meta" not in arrays or arrays["meta"].dtype.kind != "U" or arrays["meta"].shape != ():
        raise ConfigError(source, "meta", "checkpoint refused: its description is missing or malformed")
    try:
        document = json.loads(str(arrays["meta"]))
    except json.JSONDecodeError as exc:
        raise ConfigError(source, "meta", f"checkpoint refused: not JSON ({exc})") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise ConfigError(source, "meta.format", f"checkpoint refused: not a {FORMAT} file")
    if document.get("version") != VERSION:
        raise ConfigError(source, "meta.version", f"checkpoint refused: version {document.get('version')}, "
                                                  f"this build reads version {VERSION}")
    found = document.get("config_hash")
    if expected_config_hash is not None and found != expected_config_hash:
        raise ConfigError(source, "meta.config_hash",
                          f"checkpoint refused: made with config {str(found)[:12]}..., this run's config is "
                          f"{expected_config_hash[:12]}...; resume with the config the run started with")
    meta = {k: v for k, v in document.items() if k not in ("format", "version", "config_hash")}
    maps = {k[len(MAP_PREFIX):]: v for k, v in arrays.items() if k.startswith(MAP_PREFIX)}
    return Checkpoint(str(found), meta, maps)
