"""Checkpoints: one .npz, written atomically, read without pickle, refused when it does not fit.

The arrays of the sensorimotor map (`map.` + a `SensorimotorFile`'s keys) sit beside one
JSON document under `meta` (a `CheckpointDocument`: the run state, the excitation
history, the Q table, the random generator, the world's snapshot). A checkpoint names the
config it was made with, and the build that wrote it; resuming under another config is
refused. Every refusal is one line: the file, the field, what is wrong, and which build
wrote the checkpoint.

The document's keys and values are those of the builds before it was declared; the
additions (`build`, and `motion` and `line_faults`, which are left out while they hold
nothing) are optional, so their checkpoints resume.

A checkpoint is taken at a tick boundary: at the stage boundaries and periods with the arm
deactivated (`motion` left out: activation seeds it from where the arm stands), or when a
signal or a device fault stops the run, from the record of the tick as it began, with the
arm as it was moving then (`motion`: the set-point and when it was sent).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Annotated, Any, Final, Literal

import numpy as np
import pydantic
from pydantic import ConfigDict, Field

from hal.config_schema import ConfigError
from hal.files import atomic_write_bytes
from pointing.learner.attempt import PolicyState
from pointing.learner.habituation import HabituationState
from pointing.learner.npz import nested, npz_bytes, read_npz
from pointing.learner.schema import (
    AS_INT,
    AS_TEXT,
    Document,
    Float,
    Header,
    Int,
    Text,
    Utf8Text,
    utf8_array,
    validate,
    validate_json,
)
from pointing.learner.sensorimotor import SensorimotorFile
from pointing.run.state import RunState

FORMAT: Final = "pointing.checkpoint"
VERSION: Final = 1
MAP_PREFIX = "map."
UNRECORDED = "an earlier build, which did not record itself"


@functools.cache
def this_build() -> str:
    try:
        version = metadata.version("pointing-stack")
    except metadata.PackageNotFoundError:
        version = "unknown"
    return f"pointing-stack {version} (checkpoint version {VERSION})"


class PcgWords(Document):
    state: Int
    inc: Int


class RngState(Document):
    """numpy's `bit_generator.state` of the learner's PCG64 generator."""

    bit_generator: Literal["PCG64"]
    state: PcgWords
    has_uint32: Int
    uinteger: Int


class MotionState(Document):
    """`hal.safety.Motion`: the arm's last set-point (rad) and when it was sent (s, the arm's clock)."""

    setpoint: tuple[Float, ...]
    sent_at_s: Float


def _left_out(value: Any) -> bool:
    return value is None


class CheckpointDocument(Header):
    """The JSON document of a checkpoint (`meta`)."""

    format: Annotated[Literal["pointing.checkpoint"], AS_TEXT] = FORMAT
    version: Annotated[Literal[1], AS_INT] = VERSION
    config_hash: Text
    build: Text | None = None  # which build wrote it; the builds before this field say nothing
    state: RunState
    habituation: HabituationState
    policy: PolicyState
    rng: RngState
    world: dict[str, Any] | None  # the backend's snapshot, its own to check (None: not resumable)
    events_offset: Annotated[Int, Field(ge=0)]  # bytes of events.jsonl the checkpoint accounts for
    wall_time_s: Annotated[Float, Field(ge=0.0)]
    # the arm's motion state when the run stopped in mid-course (None: seed it on activation)
    motion: Annotated[MotionState | None, Field(exclude_if=_left_out)] = None
    # the line-fault counters of the sessions so far, by line (None: none, or no line)
    line_faults: Annotated[dict[str, dict[str, Annotated[Int, Field(ge=0)]]] | None,
                           Field(exclude_if=_left_out)] = None


class CheckpointFile(Document):
    """The .npz: the document as JSON text, and the map's arrays, checked once the document
    has said which build wrote them."""

    meta: Utf8Text
    map: dict[str, Any]


class _Preamble(pydantic.BaseModel):
    """What any version of the document says first: what it is, its version, its build."""

    model_config = ConfigDict(extra="ignore")
    format: Literal["pointing.checkpoint"]
    version: Int
    build: Text | None = None


DOCUMENT: pydantic.TypeAdapter[CheckpointDocument] = pydantic.TypeAdapter(CheckpointDocument)
PREAMBLE: pydantic.TypeAdapter[_Preamble] = pydantic.TypeAdapter(_Preamble)


@dataclass
class Checkpoint:
    config_hash: str
    meta: dict[str, Any]  # the document as plain JSON values, less format, version and config_hash
    map_arrays: dict[str, np.ndarray]  # the map's arrays, `map.` removed from their keys
    document: CheckpointDocument
    map: SensorimotorFile

    @property
    def build(self) -> str:
        return self.document.build or UNRECORDED


def write(path: Path, document: CheckpointDocument, map_arrays: dict[str, np.ndarray]) -> None:
    """The checkpoint file at `path`, atomically. Raises OSError (it could not be written)."""
    atomic_write_bytes(path, encoded(document, map_arrays))


def encoded(document: CheckpointDocument, map_arrays: dict[str, np.ndarray]) -> bytes:
    """The checkpoint file's bytes: what `write` writes (a runner encodes at the tick and
    writes off the loop's thread)."""
    arrays = {MAP_PREFIX + k: v for k, v in map_arrays.items()}
    # pydantic's own serializer (no intermediate dicts), as UTF-8 bytes: a checkpoint is
    # written at every stage boundary and period, so its cost is paid dozens of times a run.
    arrays["meta"] = utf8_array(document.model_dump_json())
    return npz_bytes(arrays)


def refused(exc: ConfigError, build: str | None = None) -> ConfigError:
    """`exc` as a checkpoint's refusal, naming the build that wrote it when that is known."""
    by = "" if build is None else f" (written by {build})"
    return ConfigError(exc.source, exc.key, f"checkpoint refused: {exc.problem}{by}")


def read(path: Path, expected_config_hash: str | tuple[str, ...] | None = None) -> Checkpoint:
    """The checkpoint at `path`, checked to be of a config whose hash is `expected_config_hash`
    (one of them, given several: `pointing.setup.config.accepted_hashes`). Raises ConfigError
    naming the file and the field when it cannot be read, is of another version or config."""
    source = str(path)
    if not Path(path).is_file():
        raise ConfigError(source, "", "no checkpoint here (the run never reached its first one, so nothing was "
                          "learned); start it again: `pointing run --out` this directory")
    try:
        arrays = read_npz(path)
        archive = validate(CheckpointFile, nested(arrays, source), source)
        preamble = validate_json(PREAMBLE, archive.meta, source, "meta")
    except ConfigError as exc:
        raise refused(exc) from None
    build = preamble.build or UNRECORDED
    if preamble.version != VERSION:
        raise ConfigError(source, "meta.version", f"checkpoint refused: version {preamble.version}, written by "
                                                  f"{build}; this build ({this_build()}) reads version {VERSION}")
    try:
        document = validate_json(DOCUMENT, archive.meta, source, "meta")
        expected = (expected_config_hash,) if isinstance(expected_config_hash, str) else expected_config_hash
        if expected is not None and document.config_hash not in expected:
            raise ConfigError(source, "meta.config_hash",
                              f"made with config {document.config_hash[:12]}..., this run's config is "
                              f"{expected[0][:12]}...; resume with the config the run started with")
        saved_map = validate(SensorimotorFile, archive.map, source, "map")
    except ConfigError as exc:
        raise refused(exc, build) from None
    meta = {k: v for k, v in json.loads(archive.meta).items() if k not in ("format", "version", "config_hash")}
    maps = {k[len(MAP_PREFIX):]: v for k, v in arrays.items() if k.startswith(MAP_PREFIX)}
    return Checkpoint(document.config_hash, meta, maps, document, saved_map)
