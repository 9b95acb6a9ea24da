"""The hal and vision values a recording holds, as JSON and back, exactly.

Floats go through JSON as Python writes them (the shortest text that reads back as the
same double), so a value read back equals the one recorded bit for bit: the replay's
comparisons are exact, not within a tolerance.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hal.arm import MoveResult
from hal.types import CommandResult, JointState
from pointing.perception.vision import Blob, Detections


def floats(values: Any) -> list[float]:
    return [float(v) for v in np.asarray(values, dtype=float).ravel()]


def degrees(radians: Any) -> list[float]:
    """For the plots only: what the replay compares is in radians."""
    return [round(float(v), 4) for v in np.degrees(np.asarray(radians, dtype=float)).ravel()]


def state_json(state: JointState) -> dict[str, Any]:
    return {"names": list(state.names), "positions": floats(state.positions), "timestamp": float(state.timestamp),
            "held": {k: float(v) for k, v in state.held.items()}}


def state_of(data: Mapping[str, Any]) -> JointState:
    return JointState(tuple(data["names"]), np.array(data["positions"], dtype=float), float(data["timestamp"]),
                      {k: float(v) for k, v in data["held"].items()})


def command_json(result: CommandResult) -> dict[str, Any]:
    return {"requested": floats(result.requested), "sent": floats(result.sent), "clipped": bool(result.clipped),
            "reasons": list(result.reasons)}


def command_of(data: Mapping[str, Any]) -> CommandResult:
    return CommandResult(np.array(data["requested"], dtype=float), np.array(data["sent"], dtype=float),
                         bool(data["clipped"]), tuple(data["reasons"]))


def move_of(data: Mapping[str, Any]) -> MoveResult:
    return MoveResult(state_of(data["state"]), command_of(data["target"]))


def blob_json(blob: Blob | None) -> dict[str, Any] | None:
    if blob is None:
        return None
    return {"centre": [float(blob.centre[0]), float(blob.centre[1])], "area_px": int(blob.area_px),
            "bbox": [int(v) for v in blob.bbox]}


def blob_of(data: Mapping[str, Any] | None) -> Blob | None:
    if data is None:
        return None
    x, y, w, h = (int(v) for v in data["bbox"])
    return Blob((float(data["centre"][0]), float(data["centre"][1])), int(data["area_px"]), (x, y, w, h))


def detections_json(detections: Detections) -> dict[str, Any]:
    """A colour not found is left out (topics: no field is null)."""
    return without_nulls({"hand": blob_json(detections.hand), "object": blob_json(detections.object),
                          "hand_regions": int(detections.hand_regions),
                          "object_regions": int(detections.object_regions)})


def detections_of(data: Mapping[str, Any]) -> Detections:
    # .get: recordings of earlier builds hold a colour not found as null, these leave it out
    return Detections(blob_of(data.get("hand")), blob_of(data.get("object")), int(data["hand_regions"]),
                      int(data["object_regions"]))


def without_nulls(value: Any) -> Any:
    """`value` with every null member of its objects left out, at any depth: a field that has no
    value yet is absent, so that every field has the one type its schema gives it."""
    if isinstance(value, Mapping):
        return {k: without_nulls(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [without_nulls(v) for v in value]
    return value


def plain(value: Any) -> Any:
    """A JSON value for an argument or a result (enums by value, arrays as lists)."""
    if isinstance(value, JointState):
        return state_json(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "value") and isinstance(value.value, str):  # an Enum of ours
        return value.value
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value
