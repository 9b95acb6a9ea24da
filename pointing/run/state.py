"""Everything a run has learned and recorded, in plain values a checkpoint can hold.

Learned models (the sensorimotor map, the Q table, the excitation history) live in their
own objects; this is the rest: where the LCAS schedule is, the counters, and the records
that become metrics.json.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from pointing.learner.lcas import Stage


@dataclass
class StageRecord:
    name: str
    start_iteration: int
    end_iteration: int | None = None
    stimuli: int = 0


@dataclass
class RunState:
    stage: str = Stage.A_BABBLING.value
    iteration: int = 0  # MRAN training iterations (partial_fit calls)
    stimulus: int = 0  # stimuli seen in the whole run
    tick: int = 0
    episode: int = 0  # pointing episodes finished
    attempts: int = 0  # attempts in the current episode
    target_px: list[float] | None = None  # the current out-of-reach object, where first seen
    reacted_joints: list[float] | None = None  # the pose the demonstrator recognised
    reacted_hand_px: list[float] | None = None  # where the hand was seen in that pose
    capture_tries: int = 0
    pending: list[str] = field(default_factory=list)  # I/O still owed to the world
    stages: list[StageRecord] = field(default_factory=list)
    neurons: list[int] = field(default_factory=list)
    erms: list[float] = field(default_factory=list)
    excitation: list[dict[str, Any]] = field(default_factory=list)
    attempts_per_episode: list[int] = field(default_factory=list)
    episode_success: list[bool] = field(default_factory=list)
    interactions: int = 0
    trajectories: list[dict[str, Any]] = field(default_factory=list)
    memory: list[dict[str, list[float]]] = field(default_factory=list)  # pointing patterns
    reach_memory: list[dict[str, list[float]]] = field(default_factory=list)  # hand-eye samples
    reaching_end_iteration: int | None = None
    neurons_at_reaching_end: int | None = None
    rest_px: list[float] | None = None  # where the hand appears at rest, seen at the first rest
    hand_unseen: int = 0
    forced_saturations: list[str] = field(default_factory=list)
    finished: bool = False

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any], source: str) -> RunState:
        known = set(cls.__dataclass_fields__)
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"{source}: run state: unknown fields {sorted(unknown)}")
        values = dict(data)
        try:
            values["stages"] = [StageRecord(**s) for s in values.get("stages", [])]
            Stage(values.get("stage", Stage.A_BABBLING.value))
            return cls(**values)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{source}: run state: {exc}") from None

    @property
    def current_stage(self) -> Stage:
        return Stage(self.stage)
