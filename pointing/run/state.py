"""Everything a run has learned and recorded, in plain values a checkpoint can hold.

Learned models (the sensorimotor map, the Q table, the excitation history) live in their
own objects; this is the rest: where the LCAS schedule is, the counters, and the records
that become metrics.json.

The records are typed, and the types are the schema of the run state in a checkpoint:
`RUN_STATE` validates the JSON against these dataclasses and TypedDicts themselves
(strictly: nothing is coerced, an unknown key is refused; a run-state key left out takes
its default, as it always did, while a record's keys are all required). The JSON is that
of the build before them: a pending action is its enum's value, a sample or a pattern an
object with the same keys.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Annotated, Any

import pydantic
from pydantic import AfterValidator, Field, with_config
from typing_extensions import TypedDict

from hal.config_schema import ConfigError
from hal.demonstrator import Placement
from pointing.learner.lcas import Stage
from pointing.learner.schema import RECORD, validate_json


def _a_stage(name: str) -> str:
    if name not in Stage._value2member_map_:
        raise ValueError(f"{name!r} is not a stage; allowed: {', '.join(s.value for s in Stage)}")
    return name


StageName = Annotated[str, AfterValidator(_a_stage)]
"""A `Stage` by its value, as the records and metrics.json write it."""


class PendingAction(StrEnum):
    """I/O a tick still owes the world before it may move and look."""

    GO_TO_REST = "go_to_rest"
    PLACE_IN_REACH = "place_in_reach"
    PLACE_OUT_OF_REACH = "place_out_of_reach"


@with_config(RECORD)
@dataclass(frozen=True)
class ReachSample:
    """A hand-eye sample: where the hand was seen (px) with the joints (rad) that put it there."""

    hand_px: tuple[float, float]
    joints: tuple[float, ...]

    @classmethod
    def of(cls, hand_px: Iterable[float], joints: Iterable[float]) -> ReachSample:
        return cls(_pixel(hand_px), tuple(float(v) for v in joints))


@with_config(RECORD)
@dataclass(frozen=True)
class PointingPattern:
    """A stored pointing gesture: the object where first seen (px), the pose the
    demonstrator recognised (rad), and where the hand was seen in it (px; None if unseen)."""

    target_px: tuple[float, float]
    joints: tuple[float, ...]
    hand_px: tuple[float, float] | None

    @classmethod
    def of(cls, target_px: Iterable[float], joints: Iterable[float],
           hand_px: Iterable[float] | None) -> PointingPattern:
        return cls(_pixel(target_px), tuple(float(v) for v in joints), None if hand_px is None else _pixel(hand_px))


@with_config(RECORD)
@dataclass(frozen=True)
class PlacementInForce:
    """What the world was last asked to be (ours): the placement the demonstrator made,
    whether it has since handed the object over to the hand (after it saw pointing), and its
    own note of where (`Demonstrator.note`: the sim's table metres; a person's: None). A run
    resumed where the world could not be saved has the demonstrator make it again."""

    placement: Placement
    handed_over: bool
    note: dict[str, Any] | None


def _pixel(p: Iterable[float]) -> tuple[float, float]:
    u, v = p
    return float(u), float(v)


@with_config(RECORD)
@dataclass
class StageRecord:
    name: StageName
    start_iteration: int
    end_iteration: int | None = None
    stimuli: int = 0


@with_config(RECORD)
class ExcitationRecord(TypedDict):
    """One stimulus of metrics.json's excitation history."""

    stimulus: int
    stage: StageName
    G: float
    S: float
    saturated: bool


@with_config(RECORD)
class Move(TypedDict):
    kind: str  # "mran", "q" or "random"
    joints_deg: list[float]
    hand_px: list[float] | None


@with_config(RECORD)
class Trajectory(TypedDict):
    """The moves of one pointing episode, for metrics.json."""

    episode: int
    target_px: list[float] | None
    start_px: list[float] | None
    moves: list[Move]


@with_config(RECORD)
@dataclass
class RunState:
    stage: StageName = Stage.A_BABBLING.value
    iteration: int = 0  # MRAN training iterations (partial_fit calls)
    stimulus: int = 0  # stimuli seen in the whole run
    tick: int = 0
    episode: int = 0  # pointing episodes finished
    attempts: int = 0  # attempts in the current episode
    target_px: list[float] | None = None  # the current out-of-reach object, where first seen
    reacted_joints: list[float] | None = None  # the pose the demonstrator recognised
    reacted_hand_px: list[float] | None = None  # where the hand was seen in that pose
    capture_tries: int = 0
    pending: list[PendingAction] = field(default_factory=list)  # I/O still owed to the world
    stages: list[StageRecord] = field(default_factory=list)
    neurons: list[int] = field(default_factory=list)
    erms: list[float] = field(default_factory=list)
    excitation: list[ExcitationRecord] = field(default_factory=list)
    attempts_per_episode: list[int] = field(default_factory=list)
    episode_success: list[bool] = field(default_factory=list)
    interactions: int = 0
    trajectories: list[Trajectory] = field(default_factory=list)
    memory: list[PointingPattern] = field(default_factory=list)  # pointing patterns
    reach_memory: list[ReachSample] = field(default_factory=list)  # hand-eye samples
    # how many of them (the first ones) a reaching replay has had; left out of the JSON while
    # none, as the builds before it wrote the state
    reach_replayed: Annotated[int, Field(exclude_if=lambda v: v == 0)] = 0
    reaching_end_iteration: int | None = None
    neurons_at_reaching_end: int | None = None
    rest_px: list[float] | None = None  # where the hand appears at rest, seen at the first rest
    hand_unseen: int = 0
    forced_saturations: list[StageName] = field(default_factory=list)
    finished: bool = False
    # the placement in force; left out of the JSON while there is none, as the builds
    # before it wrote the state
    in_force: Annotated[PlacementInForce | None, Field(exclude_if=lambda v: v is None)] = None

    def to_json(self) -> dict[str, Any]:
        """Plain JSON values: records as objects, pending actions as their values."""
        return RUN_STATE.dump_python(self, mode="json")

    @classmethod
    def from_json(cls, data: Any, source: str, prefix: str = "state") -> RunState:
        """`to_json` output back; ConfigError naming `source` and the field (after `prefix`)
        if it is not a run state."""
        try:
            text = json.dumps(data, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ConfigError(source, prefix, f"not JSON values ({exc})") from None
        return validate_json(RUN_STATE, text, source, prefix)

    @property
    def current_stage(self) -> Stage:
        return Stage(self.stage)


RUN_STATE: pydantic.TypeAdapter[RunState] = pydantic.TypeAdapter(RunState)
"""The run state's schema: these types, validated from a checkpoint's JSON."""

