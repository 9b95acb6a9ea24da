"""What a learner is made of and the parameters its experiment runs with, as plain typed
objects: `pointing.setup` builds them from the config, `pointing.run` runs them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from pointing.learner.attempt import AttemptPolicy
from pointing.learner.habituation import Habituation, Saturation
from pointing.learner.sensorimotor import SensorimotorMap

__all__ = ["Learner", "LearnerParams"]


@dataclass(frozen=True)
class LearnerParams:
    episodes: int
    max_attempts: int
    max_stimuli: int
    replay_passes: int
    reach_replay_passes: int
    reach_refine_passes: int
    reach_replay_growth: Literal["first_pass", "new_samples"]  # which samples the first replay pass may grow on
    checkpoint_every: int
    cover_threshold_px: float
    partly_hidden: Literal["whole", "visible"]  # "whole": a partly hidden object is measured where it was seen whole
    rest_pose: tuple[float, float]
    rest_radius_px: float
    rehearsal_per_pattern: int
    line_samples: int
    line_span: tuple[float, float]
    eye_px: tuple[float, float] | None  # None: the line runs from the hand through the object
    babbling_novelty: str  # "error": ||e|| > e1 is novel; "grew": only growth is
    rehearsal_nearest: int
    at_limit: float  # rad: a joint this near a limit is a censored target
    keep_pattern: Literal["captured", "reacted"] = "captured"  # when a pointing pattern is stored
    at_limit_applies: Literal["all", "patterns", "elbow", "hand_eye_elbow"] = "all"  # which samples at_limit censors
    # "window": replay the pointing memory until each stored pose is within replay_window of
    # the map's output for its target (rad, per joint), at most replay_max_passes passes;
    # "window_grow": the patterns outside it may grow a unit in those passes
    replay_until: Literal["passes", "window", "window_grow"] = "passes"
    replay_max_passes: int = 6
    replay_window: tuple[float, ...] = ()
    # "band_end": a pointing pattern's straight elbow trains to the far end of the censored
    # band, past the limit; "stored": to the stored value, free up to that end
    straight_elbow: Literal["stored", "band_end"] = "stored"
    capture_retries: int = 3
    trajectories_kept: int = 30


@dataclass
class Learner:
    """The learned parts: the hand-eye map, the attempt module, the excitation."""

    sensorimotor: SensorimotorMap
    policy: AttemptPolicy
    habituation: Habituation
    saturation: Saturation
