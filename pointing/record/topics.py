"""The recording's topics and the JSON schemas of the ones that are ours (docs/recording.md).

Layouts and scripts rely on these names; add topics, never rename one. Every message has
the MCAP log time of the wall clock (ns since the epoch); ours carry `seq` (one counter per
session, the order the calls were made in), `tick` (the experiment's tick) and
`backend_time_s` (the backend's own clock: simulated time in the sim) as well.
Angles are radians; `*_deg` copies are there for the plots only. No field is ever null: one
that has no value yet (S before the first stimulus, a colour the vision did not find) is left
out, so that each field has the one JSON type its schema names, which Foxglove's JSON-schema
reader needs (it turns a schema into its own message definition and drops a topic whose schema
has a property without one plain type).
"""

from __future__ import annotations

from typing import Any, Final

SESSION: Final = "/session"  # one message at the start of each segment
JOINTS: Final = "/arm/joints"  # every read and command inside the safety layer
MOVES: Final = "/arm/moves"  # the learner's own arm calls (move_to, read) and their results
IMAGE: Final = "/camera/image"  # foxglove.CompressedImage, every frame_stride-th look
ANNOTATIONS: Final = "/camera/annotations"  # foxglove.ImageAnnotations, with each kept image
DETECTIONS: Final = "/vision/detections"  # every look: the detections as numbers
LEARNER: Final = "/learner"  # one per tick: what was learned
DEMONSTRATOR: Final = "/demonstrator"  # every call to the demonstrator, its arguments and result
EVENTS: Final = "/events"  # every entry of events.jsonl

TAPE_TOPICS: Final = (MOVES, DETECTIONS, DEMONSTRATOR)
"""The learner-level calls `pointing replay` plays back, in `seq` order."""

_NUM: Final = {"type": "number"}
_INT: Final = {"type": "integer"}
_VEC: Final = {"type": "array", "items": _NUM}
_STAMP: Final = {"seq": _INT, "tick": _INT, "backend_time_s": _NUM}


def _one_of(*names: str) -> dict[str, Any]:
    return {"type": "string", "enum": list(names)}


def _object(title: str, description: str, **properties: Any) -> dict[str, Any]:
    return {"title": title, "description": description, "type": "object",
            "properties": {**_STAMP, **properties}}


_HELD = {"type": "object", "properties": {}, "additionalProperties": _NUM, "description": "held joints by name, rad"}
_REASONS = {"type": "array", "items": {"type": "string"}}
_STATE = {"type": "object", "description": "a hal JointState",
          "properties": {"names": {"type": "array", "items": {"type": "string"}}, "positions": _VEC,
                         "timestamp": _NUM, "held": _HELD}}
_COMMAND = {"type": "object", "description": "a hal CommandResult: what was asked, what was sent, why it differs",
            "properties": {"requested": _VEC, "sent": _VEC, "clipped": {"type": "boolean"}, "reasons": _REASONS}}
_BLOB = {"type": "object", "description": "the largest region of a colour; left out when there is none",
         "properties": {"centre": _VEC, "area_px": _INT, "bbox": {"type": "array", "items": _INT}}}

SCHEMAS: Final[dict[str, dict[str, Any]]] = {
    SESSION: _object("pointing.Session", "a segment of the session: a run or one of its resumes",
                     segment=_INT, start_tick=_INT, resumed={"type": "boolean"}, backend={"type": "string"},
                     config_hash={"type": "string"}, frame_stride=_INT, jpeg_quality=_INT),
    JOINTS: _object("pointing.JointTrace", "kind 'read': measured positions; kind 'command': the set-point "
                    "asked for, the one sent, and whether and why the safety layer limited it",
                    kind=_one_of("read", "command"), measured_deg=_VEC, held=_HELD,
                    requested_deg=_VEC, commanded_deg=_VEC, limited={"type": "boolean"},
                    reasons=_REASONS),
    MOVES: _object("pointing.ArmCall", "call 'move_to': the goal and its MoveResult; call 'read': the state",
                   call=_one_of("move_to", "read"), goal=_VEC, target=_COMMAND, state=_STATE,
                   positions_deg=_VEC),
    DETECTIONS: _object("pointing.Detections", "a look: the frame's sequence and its detections, blobs exactly",
                        call=_one_of("look"), frame_sequence=_INT, frame_time_s=_NUM, hand=_BLOB,
                        object=_BLOB, hand_regions=_INT, object_regions=_INT, image_kept={"type": "boolean"}),
    DEMONSTRATOR: _object("pointing.DemonstratorCall", "a call to the demonstrator with its arguments and "
                          "result (`result`: whatever the call returned, any JSON, so not in the properties)",
                          call=_one_of("place", "watch", "note", "place_again", "unseen"),
                          args={"type": "object", "properties": {}}),
    LEARNER: _object("pointing.LearnerTick", "after each tick: where the schedule is and what was learned",
                     stage={"type": "string"}, iteration=_INT, stimulus=_INT, episode=_INT, attempts=_INT,
                     G=_NUM, S={"type": "number", "description": "left out before the first stimulus"},
                     saturated={"type": "boolean", "description": "left out before the first stimulus"},
                     neurons=_INT, erms={"type": "number", "description": "left out before the first training"},
                     temperature=_NUM,
                     patterns={"type": "array", "description": "pointing patterns stored in this tick",
                               "items": {"type": "object", "properties": {
                                   "target_px": _VEC, "joints": _VEC,
                                   "hand_px": {**_VEC, "description": "left out when the hand was not seen"}}}}),
    EVENTS: _object("pointing.Event", "an entry of events.jsonl as it was logged", kind={"type": "string"},
                    stage={"type": "string"}),
}
