"""The recording as the experiment's world: an arm, eyes and a demonstrator that return what
the session's devices returned, after checking that each request is exactly the recorded one.

Nothing here is simulated or sim-specific: a session recorded on the lab's arm plays back
the same way. The first request that differs (another goal, another placement, a call of
another kind, a call at another tick) stops the replay with a `Diverged`; a request past
the end of the recording with a `RanOut`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hal.arm import MoveResult
from hal.demonstrator import Demonstrator, Placement
from hal.spec import JointLimits
from hal.types import JointState
from pointing.perception.percept import Eyes, Sight
from pointing.record import codec, topics
from pointing.record.tape import place_again_args


class Diverged(Exception):
    """The learner asked for something other than what it asked for in the session."""

    def __init__(self, tick: int, channel: str, expected: Any, got: Any) -> None:
        self.tick, self.channel, self.expected, self.got = tick, channel, expected, got
        super().__init__(f"tick {tick}, {channel}: expected {expected!r}, got {got!r}")


class RanOut(Diverged):
    """The learner asked for more than the session recorded: its world runs out here."""


@dataclass(frozen=True)
class Call:
    topic: str
    message: dict[str, Any]


class Tape:
    """The session's learner-level calls in the order they were made."""

    def __init__(self, calls: Sequence[Call], tick: Callable[[], int]) -> None:
        self.calls = list(calls)
        self.position = 0
        self.tick = tick

    @property
    def left(self) -> list[Call]:
        return self.calls[self.position:]

    def take(self, topic: str, call: str, **request: Any) -> dict[str, Any]:
        """The next recorded call, which must be this one, with these arguments."""
        asked = {"call": call, **request}
        if self.position >= len(self.calls):
            raise RanOut(self.tick(), topic, "nothing: the recording ends here", asked)
        recorded = self.calls[self.position]
        message = recorded.message
        expected = {"call": message.get("call"), **{k: message.get(k) for k in request}}
        if recorded.topic != topic or expected != asked:
            raise Diverged(self.tick(), topic, {"topic": recorded.topic, **expected}, {"topic": topic, **asked})
        if message.get("tick") != self.tick():
            raise Diverged(self.tick(), topic, {"tick": message.get("tick"), "call": call},
                           {"tick": self.tick(), "call": call})
        self.position += 1
        return message


class TapeArm:
    def __init__(self, tape: Tape, limits: tuple[JointLimits, ...]) -> None:
        self.tape = tape
        self._limits = limits

    @property
    def limits(self) -> tuple[JointLimits, ...]:
        return self._limits

    def read(self) -> JointState:
        return codec.state_of(self.tape.take(topics.MOVES, "read")["state"])

    def move_to(self, positions: np.ndarray) -> MoveResult:
        return codec.move_of(self.tape.take(topics.MOVES, "move_to", goal=codec.floats(positions)))


class TapeEyes(Eyes):
    """Looks that return the recorded detections (no camera: `Eyes.__init__` is not called)."""

    def __init__(self, tape: Tape, camera_name: str) -> None:
        self.tape = tape
        self.camera_name = camera_name

    @property
    def device_name(self) -> str:
        return self.camera_name

    def look(self) -> Sight:
        message = self.tape.take(topics.DETECTIONS, "look")
        return Sight(codec.detections_of(message), int(message["frame_sequence"]))


class TapeDemonstrator(Demonstrator):
    def __init__(self, tape: Tape) -> None:
        self.tape = tape

    def place(self, placement: Placement) -> None:
        self.tape.take(topics.DEMONSTRATOR, "place", args={"placement": placement.value})

    def watch(self, state: JointState) -> bool:
        return bool(self.tape.take(topics.DEMONSTRATOR, "watch", args={"state": codec.state_json(state)})["result"])

    def unseen(self, problem: str) -> bool:
        return bool(self.tape.take(topics.DEMONSTRATOR, "unseen", args={"problem": problem})["result"])

    def note(self) -> dict[str, Any] | None:
        result: dict[str, Any] | None = self.tape.take(topics.DEMONSTRATOR, "note", args={})["result"]
        return result

    def place_again(self, placement: Placement, *, handed_over: bool, note: Mapping[str, Any] | None,
                    seen_px: Sequence[float] | None = None) -> None:
        self.tape.take(topics.DEMONSTRATOR, "place_again", args=place_again_args(placement, handed_over, note, seen_px))


@dataclass(frozen=True)
class TapeWorld:
    arm: TapeArm
    demonstrator: TapeDemonstrator
