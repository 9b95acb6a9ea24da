"""Recording decorators around what the experiment acts on: every learner-level call to the
arm, the eyes and the demonstrator is recorded in call order, with its request and its
result, so that `pointing replay` can play the session back as the experiment's world.

They pass every call through unchanged and change nothing the learner sees: a run with
recording on learns exactly what it learns with recording off.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from hal.arm import ArmInterface, MoveResult
from hal.demonstrator import Demonstrator, Placement
from hal.spec import JointLimits
from hal.types import Frame, JointState
from pointing.perception.percept import Eyes, Sight
from pointing.record import codec, topics
from pointing.record.frames import FrameKeeper


class Recorder(Protocol):
    """What the decorators log to (a `SessionRecorder`)."""

    frames: FrameKeeper

    def call(self, topic: str, message: dict[str, Any]) -> None: ...
    def look(self, sight: Sight, frame: Frame) -> None: ...


class RecordingArm:
    """The experiment's arm: `move_to` and `read` as the learner made them."""

    def __init__(self, arm: ArmInterface, recorder: Recorder) -> None:
        self.arm = arm
        self.recorder = recorder

    @property
    def limits(self) -> tuple[JointLimits, ...]:
        return self.arm.limits

    def read(self) -> JointState:
        state = self.arm.read()
        self.recorder.call(topics.MOVES, {"call": "read", "state": codec.state_json(state),
                                          "positions_deg": codec.degrees(state.positions)})
        return state

    def move_to(self, positions: np.ndarray) -> MoveResult:
        goal = codec.floats(positions)
        result = self.arm.move_to(positions)
        self.recorder.call(topics.MOVES, {"call": "move_to", "goal": goal, "target": codec.command_json(result.target),
                                          "state": codec.state_json(result.state),
                                          "positions_deg": codec.degrees(result.state.positions)})
        return result


class RecordingEyes(Eyes):
    """The experiment's eyes: every look with its frame (`find_object` looks through `look`).
    A frame the recording keeps is asked for whole (the camera's other frames may be only
    what the vision selects from); the detections are the same either way."""

    def __init__(self, eyes: Eyes, recorder: Recorder) -> None:
        super().__init__(eyes.camera, eyes.segmenter, eyes.max_age, eyes.show)
        self.recorder = recorder

    def look_with_frame(self, whole: bool = False) -> tuple[Sight, Frame]:
        sight, frame = super().look_with_frame(whole or self.recorder.frames.keeps_next())
        self.recorder.look(sight, frame)
        return sight, frame


class RecordingDemonstrator(Demonstrator):
    """The demonstrator, each call with its arguments and its result."""

    def __init__(self, demonstrator: Demonstrator, recorder: Recorder) -> None:
        self.demonstrator = demonstrator
        self.recorder = recorder

    def _record(self, call: str, args: dict[str, Any], result: Any) -> None:
        self.recorder.call(topics.DEMONSTRATOR,
                           {"call": call, "args": codec.plain(args), "result": codec.plain(result)})

    def place(self, placement: Placement) -> None:
        self.demonstrator.place(placement)
        self._record("place", {"placement": placement}, None)

    def watch(self, state: JointState) -> bool:
        reacted = self.demonstrator.watch(state)
        self._record("watch", {"state": state}, bool(reacted))
        return reacted

    def unseen(self, problem: str) -> bool:
        again = self.demonstrator.unseen(problem)
        self._record("unseen", {"problem": problem}, bool(again))
        return again

    def note(self) -> dict[str, Any] | None:
        note = self.demonstrator.note()
        self._record("note", {}, note)
        return note

    def place_again(self, placement: Placement, *, handed_over: bool, note: Mapping[str, Any] | None,
                    seen_px: Sequence[float] | None = None) -> None:
        self.demonstrator.place_again(placement, handed_over=handed_over, note=note, seen_px=seen_px)
        self._record("place_again", place_again_args(placement, handed_over, note, seen_px), None)


def place_again_args(placement: Placement, handed_over: bool, note: Mapping[str, Any] | None,
                     seen_px: Sequence[float] | None) -> dict[str, Any]:
    """`place_again`'s arguments as the recording and the replay compare them."""
    return codec.plain({"placement": placement, "handed_over": handed_over, "note": note,
                        "seen_px": None if seen_px is None else codec.floats(seen_px)})


@dataclass(frozen=True)
class RecordedWorld:
    """The experiment's `World` with every call recorded."""

    arm: RecordingArm
    demonstrator: RecordingDemonstrator
