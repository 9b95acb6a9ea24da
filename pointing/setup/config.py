"""The schema of `pointing.toml`, validated once at the edge.

Every field carries its unit in its name and, in its description, where its value comes
from: (paper) for the paper's constants, (ours) for our reading of what it leaves open.
The core never sees this module's models; it gets the plain objects `to_*` builds.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from inspect import isclass
from pathlib import Path
from typing import Any, Literal

import pydantic
from pydantic import Field, PrivateAttr, field_validator, model_validator
from pydantic.fields import FieldInfo

from hal.config_schema import ConfigError, ElbowRangeDeg, ShoulderRangeDeg, Strict, interval, read_toml, validate
from hal.demonstrator import PersonSpec
from hal.geometry import PointingCriterion
from hal.registry import BACKEND_SECTIONS, BACKENDS, RobotSpec, backend
from hal.spec import ArmSpec, CameraSpec, JointLimits, SafetySpec


class LimitsDeg(Strict):
    j1: ShoulderRangeDeg = Field((30.0, 110.0), description="shoulder J1 range, deg (paper)")
    j2: ElbowRangeDeg = Field((60.0, 180.0), description="interior elbow J2 range, deg, 180 = straight (paper)")


HELD_JOINTS = ("j3", "j4", "j5", "j6")  # the lab arm's six joints: j1, j2 move, these four are held


def _unset_or_pair(v: list[float], what: str) -> list[float]:
    """A point given as [] (unset) or two finite numbers; ValueError otherwise."""
    if v and (len(v) != 2 or not all(math.isfinite(x) for x in v)):
        raise ValueError(f"need [] or two finite numbers {what}, got {list(v)}")
    return v


class ArmConfig(Strict):
    link_lengths_m: tuple[float, float] = Field(
        (0.14, 0.20), description="upper and lower limb L1, L2, m (paper, read as cm)"
    )
    plane_height_m: float = Field(
        0.06, gt=0.0, le=1.0, description="height of the arm's plane above the table, m (ours)"
    )
    limits_deg: LimitsDeg = LimitsDeg()
    held_deg: dict[str, float] = Field(
        default_factory=lambda: dict.fromkeys(HELD_JOINTS, 0.0),
        description="the four held joints and their hold positions, deg (paper: fixed)",
    )

    @field_validator("link_lengths_m")
    @classmethod
    def _lengths(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not all(0.0 < x <= 5.0 for x in v):
            raise ValueError(f"link lengths must be in (0, 5] m, got {list(v)}")
        return v

    @field_validator("held_deg")
    @classmethod
    def _held(cls, v: dict[str, float]) -> dict[str, float]:
        if set(v) != set(HELD_JOINTS):
            unknown = sorted(set(v) - set(HELD_JOINTS))
            missing = sorted(set(HELD_JOINTS) - set(v))
            said = "; ".join(s for s in (f"unknown {', '.join(unknown)}" if unknown else "",
                                         f"missing {', '.join(missing)}" if missing else "") if s)
            raise ValueError(f"the held joints are exactly {', '.join(HELD_JOINTS)} ({said})")
        for name, deg in v.items():
            if not -360.0 <= deg <= 360.0:
                raise ValueError(f"hold position of {name} must be in [-360, 360] deg, got {deg:g}")
        return v


class SafetyConfig(Strict):
    max_speed_deg_s: float = Field(90.0, gt=0.0, le=720.0, description="rate limit per joint, deg/s (ours)")
    watchdog_s: float = Field(
        1.0, gt=0.0, le=60.0, description="stop the arm when a motion gets no command this long, s (ours)"
    )
    control_period_s: float = Field(
        0.01, gt=0.0, le=0.2,
        description="control loop period, s; a simulated world's [sim] physics_hz must fit it a whole number of times (ours)",
    )
    move_timeout_s: float = Field(10.0, gt=0.0, le=600.0, description="a blocking move fails after this, s (ours)")
    arrival_tolerance_deg: float = Field(0.5, gt=0.0, le=10.0, description="a move has arrived within this, deg (ours)")
    hold_tolerance_deg: float = Field(
        2.0, gt=0.0, le=20.0, description="a held joint may drift this far before the arm stops, deg (ours)"
    )


class CameraConfig(Strict):
    width_px: int = Field(640, ge=32, le=4096, description="image width, px (ours; the paper's camera is unnamed)")
    height_px: int = Field(480, ge=32, le=4096, description="image height, px (ours)")
    max_frame_age_s: float = Field(0.5, gt=0.0, le=10.0, description="a frame older than this is refused, s (ours)")

    @model_validator(mode="after")
    def _aspect(self) -> CameraConfig:
        ratio = self.width_px / self.height_px
        if not 0.25 <= ratio <= 4.0:
            raise ValueError(
                f"width_px / height_px = {ratio:.2f} is not a camera; allowed between 0.25 and 4"
            )
        return self


class ColourConfig(Strict):
    hue_deg: tuple[float, float] = Field(description="hue range, deg 0-360; lower > upper wraps through red")
    saturation_min: float = Field(0.45, ge=0.0, le=1.0, description="minimum HSV saturation, 0-1 (ours)")
    value_min: float = Field(0.35, ge=0.0, le=1.0, description="minimum HSV value, 0-1 (ours)")

    @field_validator("hue_deg")
    @classmethod
    def _hue(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not all(0.0 <= h <= 360.0 for h in v):
            raise ValueError(f"hue values must lie in [0, 360] deg, got {list(v)}")
        if v[0] == v[1]:
            raise ValueError(f"hue range is empty: [{v[0]:g}, {v[1]:g}]")
        return v


class VisionConfig(Strict):
    cover_threshold_px: float = Field(10.0, gt=0.0, le=500.0, description="delta_cover, px (paper)")
    partly_hidden: Literal["whole", "visible"] = Field(
        "whole", description="an object the hand partly hides is measured at its centre as seen whole before the move ('whole'; what stays visible is the side away from the hand) or at the centroid of what is visible ('visible', the old reading) (ours; docs/ARCHITECTURE.md, departure 9)"
    )
    min_area_px: int = Field(20, ge=1, description="smallest region taken for a ball, px (ours)")
    kernel_px: int = Field(3, ge=1, le=31, description="morphological opening kernel, px, odd (ours)")
    hand: ColourConfig = ColourConfig(hue_deg=(15.0, 45.0))
    object: ColourConfig = ColourConfig(hue_deg=(305.0, 350.0))

    @field_validator("kernel_px")
    @classmethod
    def _odd(cls, v: int) -> int:
        if v % 2 == 0:
            raise ValueError(f"kernel_px must be odd, got {v}")
        return v


class RestConfig(Strict):
    pose_deg: tuple[float, float] = Field(
        (105.0, 70.0), description="rest pose (J1, J2), deg; the robot's 'I am saturated' signal (ours)"
    )
    radius_px: float = Field(25.0, gt=0.0, description="rest area: this radius around the rest pose's hand, px (ours)")


class PointingConfig(Strict):
    eye_offset_m: float = Field(
        0.34, gt=0.0, le=5.0, description="eye point E on the backplane, from the shoulder toward -x, m (ours)"
    )
    angle_tolerance_deg: float = Field(
        3.0, gt=0.0, le=45.0, description="max angle at E between hand and object, deg (ours)"
    )
    step_deg: float = Field(
        5.0, gt=0.0, le=45.0, description="attempt-module joint step; J2 within one step of straight counts, deg (ours)"
    )


class MranConfig(Strict):
    e1: float = Field(0.05, gt=0.0, description="growth test 1: error threshold, normalised outputs (paper)")
    e2: float = Field(0.005, gt=0.0, description="growth test 2: windowed RMS error threshold (paper)")
    e3_start: float = Field(0.4, gt=0.0, description="growth test 3: distance threshold starts here, normalised inputs (paper)")
    e3_decay: float = Field(0.999, gt=0.0, le=1.0, description="e3 = max(e3_start * e3_decay^n, e3_min), n = samples seen (paper)")
    e3_min: float = Field(0.07, gt=0.0, description="e3 floor (paper)")
    window: int = Field(48, ge=1, le=10000, description="M, samples in the RMS window (ours)")
    kappa: float = Field(0.87, gt=0.0, le=10.0, description="new unit width = kappa * nearest distance (ours)")
    p0: float = Field(1.0, gt=0.0, description="EKF covariance given to new parameters (ours)")
    q0: float = Field(0.002, ge=0.0, description="EKF process noise (ours)")
    r: float = Field(0.1, gt=0.0, description="EKF measurement noise (ours)")
    prune: bool = Field(False, description="pruning of useless units; off, as in the paper")
    prune_threshold: float = Field(0.01, gt=0.0, lt=1.0, description="prune a unit contributing less than this (ours)")
    prune_window: int = Field(48, ge=1, description="for this many samples in a row (ours)")
    winner_only: bool = Field(False, description="EMRAN: EKF on the nearest unit only (ours; off)")
    e3_clock: Literal["growth", "every"] = Field(
        "every", description="n of e3's schedule counts every learning step, replays too ('every': the paper's 'i being the learning step') or only the samples put to the growth tests ('growth'; a replay, which may not grow, leaves it; measured, not the default: docs/readings-8-9.toml) (ours; docs/ARCHITECTURE.md, departure 8)"
    )

    @model_validator(mode="after")
    def _e3(self) -> MranConfig:
        if self.e3_min > self.e3_start:
            raise ValueError(f"e3_min: {self.e3_min:g} must not exceed e3_start {self.e3_start:g}")
        return self


class HabituationConfig(Strict):
    tau: float = Field(5.0, gt=0.0, description="habituation time constant (paper)")
    alpha: float = Field(0.9, gt=0.0, description="recovery rate (paper)")
    g0: float = Field(1.0, gt=0.0, description="G0, the excitation at rest (paper)")
    phi: int = Field(5, ge=1, description="saturation looks this many stimuli back (paper)")
    psi: float = Field(0.1, gt=0.0, description="saturated only while G is below this (paper)")
    epsilon: float = Field(0.02, gt=0.0, description="and G changed less than this over phi stimuli (paper)")


class AttemptConfig(Strict):
    eta: float = Field(0.9, gt=0.0, le=1.0, description="Q-learning rate (paper)")
    gamma: float = Field(0.1, ge=0.0, lt=1.0, description="Q-learning discount (paper)")
    t_low: float = Field(1e-3, gt=0.0, description="low Boltzmann temperature of stage (c) (ours)")
    t_high: float = Field(100.0, gt=0.0, description="temperature the robot raises itself to in stage (d) (paper)")
    sectors: int = Field(8, ge=1, le=64, description="direction sectors of the state, hand minus target (ours)")
    ring_edges_px: list[float] = Field(
        [10.0, 40.0, 80.0, 160.0, 320.0], description="distance ring edges of the state, px (ours)"
    )
    q_initial: float = Field(
        1.0, ge=0.0, le=10.0, description="every Q value before its first update, where the paper is silent: 1.0 is above anything a move earns, so at the low temperature each action of a state is tried once; 0.0 keeps the first action tried in a state for ever (ours; docs/ARCHITECTURE.md, departure 6)"
    )
    executable_only: bool = Field(
        True, description="an action a joint limit would clamp to no motion is not chosen, nor counted in the successor's max, so no identical pose is repeated at a limit; false = it may be chosen (ours; departure 6)"
    )

    @field_validator("ring_edges_px")
    @classmethod
    def _rings(cls, v: list[float]) -> list[float]:
        if not v or any(b <= a for a, b in zip(v, v[1:])) or v[0] <= 0:
            raise ValueError(f"ring edges must be positive and increasing, got {v}")
        return v


class LearnerConfig(Strict):
    episodes: int = Field(30, ge=1, le=1000, description="pointing episodes, one out-of-reach object each (ours)")
    max_attempts_per_episode: int = Field(
        400, ge=1, description="the demonstrator takes the object away after this many attempts (ours)"
    )
    max_stimuli_per_stage: int = Field(
        3000, ge=16, description="a reaching stage that never saturates ends here, logged (ours)"
    )
    babbling_novelty: Literal["error", "grew"] = Field(
        "error", description="stage (a): a sample is novel (S = 0) when its error > e1 ('error', ours) or only when the MRAN grew ('grew', docs/ARCHITECTURE.md)"
    )
    replay_passes: int = Field(
        2, ge=1, le=1000, description="Network Training Module: passes over the pointing memory per new pattern (ours)"
    )
    replay_until: Literal["passes", "window", "window_grow"] = Field(
        "passes", description="Network Training Module: replay the pointing memory replay_passes times ('passes', the reading before) or, after those, on until the map's output for every stored pattern lies within the demonstrator's acceptance window of its pose (J1 within pointing.angle_tolerance_deg, the other joints within pointing.step_deg) or replay_max_passes passes in all ('window'), a pattern still outside it may then grow a unit if the MRAN's tests pass ('window_grow'; both measured, not the default: docs/learning-results.md) (ours)"
    )
    replay_max_passes: int = Field(
        6, ge=1, le=1000, description="with replay_until = 'window': at most this many passes over the pointing memory per new pattern (ours)"
    )
    straight_elbow: Literal["band_end", "stored"] = Field(
        "band_end", description="a pointing pattern whose elbow the demonstrator accepted as straight (J2 within at_limit_deg of its upper limit) trains the elbow to the far end of that censored band, the limit plus at_limit_deg, which the safety layer clips to the limit ('band_end'), or to its stored value, free up to that end ('stored', the reading before) (ours; docs/ARCHITECTURE.md, departure 11)"
    )
    reach_replay_passes: int = Field(
        2, ge=0, le=100, description="passes over the hand-eye samples when a reaching stage saturates; only the first may grow units (ours)"
    )
    reach_refine_passes: int = Field(
        4, ge=0, le=100, description="then this many more, EKF steps only: they refine the map without growing it (ours; docs/ARCHITECTURE.md, departure 8; 0 is the old reading)"
    )
    reach_replay_growth: Literal["first_pass", "new_samples"] = Field(
        "new_samples", description="the first pass of that replay may grow units only on the hand-eye samples no earlier replay has had ('new_samples': a sample is put to the growth tests when fresh and at its first replay, never again) or on every one ('first_pass', the old reading) (ours; docs/ARCHITECTURE.md, departure 8)"
    )
    line_samples: int = Field(
        4, ge=0, le=50, description="each pointing pattern is also replayed at this many points on its hand-object line (ours)"
    )
    line_span: tuple[float, float] = Field(
        (0.5, 2.0), description="those points lie between these multiples of the hand-object distance past the hand (ours)"
    )
    line_through: Literal["eye", "object"] = Field(
        "eye", description="the pointing line: from the eye through the hand ('eye', needs the eye's pixel) or from the hand through the object ('object') (ours)"
    )
    eye_px: list[float] = Field(
        [], description="where the eye point E appears in the arm's plane, [u, v] px; [] = from the calibration, or measured where the backend knows its camera (ours)"
    )
    rehearsal_per_pattern: int = Field(
        2, ge=0, le=100, description="hand-eye samples replayed beside each pointing pattern, EKF only, to keep reaching (ours)"
    )
    at_limit_deg: float = Field(
        5.0, ge=0.0, le=10.0, description="a joint this near its limit trains as 'at the limit or up to this far beyond' (censored); 0 = off (ours)"
    )
    at_limit_applies: Literal["all", "patterns", "elbow", "hand_eye_elbow"] = Field(
        "hand_eye_elbow", description="where at_limit_deg censors: every sample at every limit ('all', the reading before departure 11), only the pointing patterns, whose elbow the demonstrator accepts short of straight ('patterns': a hand-eye sample's joints are measured, not accepted), every sample at the straight elbow's limit only, J2's upper ('elbow'), or the pointing patterns at every limit and the hand-eye samples at the straight elbow's only ('hand_eye_elbow') (ours; docs/ARCHITECTURE.md, departure 5)"
    )
    rehearsal_nearest: int = Field(
        0, ge=0, le=1000, description="the first rehearsal sample is one of this many hand-eye samples nearest the pointing sample; 0 = any (ours)"
    )
    keep_pattern: Literal["captured", "reacted"] = Field(
        "reacted", description="a pointing pattern goes into the temporal memory once the demonstrator reacted to the pose, captured or not ('reacted'), or only when the robot captured the object handed over ('captured', the old reading) (ours; docs/ARCHITECTURE.md, departure 10)"
    )
    checkpoint_every: int = Field(100, ge=1, description="checkpoint every this many stimuli, and at every stage boundary")
    input_box_px: list[float] = Field(
        [], description="MRAN input box [x_min, y_min, x_max, y_max], px, mapped to [-1, 1]; [] = measured reachable workspace (ours)"
    )
    mran: MranConfig = MranConfig()
    habituation: HabituationConfig = HabituationConfig()
    attempt: AttemptConfig = AttemptConfig()

    @field_validator("line_span")
    @classmethod
    def _span(cls, v: tuple[float, float]) -> tuple[float, float]:
        return interval(v, 0.0, 10.0, "times the hand-object distance")

    @field_validator("eye_px")
    @classmethod
    def _eye(cls, v: list[float]) -> list[float]:
        return _unset_or_pair(v, "[u, v]")

    @field_validator("input_box_px")
    @classmethod
    def _box(cls, v: list[float]) -> list[float]:
        if v and (len(v) != 4 or not (v[0] < v[2] and v[1] < v[3])):
            raise ValueError(f"need x_min < x_max and y_min < y_max, got {list(v)}")
        return v


class EvaluationConfig(Strict):
    method: Literal["auto", "truth", "camera"] = Field(
        "auto", description="how fresh targets are placed and judged: 'truth' (the simulator places them and knows where they are), 'camera' (the demonstrator places each at a spot the terminal names; the camera and the encoders measure), 'auto' = truth where the backend knows it and the demonstrator is scripted, else camera (ours)"
    )
    reach_targets: int = Field(200, ge=0, le=100000, description="fresh reachable targets tested after a run (truth)")
    point_targets: int = Field(200, ge=0, le=100000, description="fresh out-of-reach targets tested after a run (truth)")
    camera_reach_targets: int = Field(10, ge=0, le=100000, description="fresh reachable targets a person places (camera) (ours)")
    camera_point_targets: int = Field(10, ge=0, le=100000, description="fresh out-of-reach targets a person places (camera) (ours)")
    beyond_hand_m: tuple[float, float] = Field(
        (0.03, 0.09), description="camera: out-of-reach spots lie this far beyond a straight arm's hand on the eye's line, m (ours)"
    )
    object_height_m: float = Field(0.015, gt=0.0, le=0.5, description="camera: height of the object's centre above the table (its radius for a ball), m (ours)")
    camera_height_m: float | None = Field(
        None, gt=0.0, le=10.0, description="camera: the lens above the table, m, for the object's parallax (it is lower than the fingertip the workspace fit was made with); unset = the backend's own camera model, or no correction (ours)"
    )
    camera_over_m: list[float] = Field(
        [], description="camera: the table point [x, y] under the lens, m; [] = the one the image's centre shows (a camera looking straight down) (ours)"
    )
    seed: int = Field(1000, ge=0, lt=2**32, description="the evaluation's own seed, never the run's (ours)")

    @field_validator("beyond_hand_m")
    @classmethod
    def _beyond(cls, v: tuple[float, float]) -> tuple[float, float]:
        return interval(v, 0.0, 2.0, "m")

    @field_validator("camera_over_m")
    @classmethod
    def _over(cls, v: list[float]) -> list[float]:
        return _unset_or_pair(v, "[x, y] m")

    @model_validator(mode="after")
    def _parallax(self) -> EvaluationConfig:
        if self.camera_over_m and self.camera_height_m is None:
            raise ValueError("camera_over_m needs camera_height_m: the point under the lens corrects nothing "
                             "without the lens's height")
        return self


class DemonstratorConfig(Strict):
    kind: Literal["auto", "person", "scripted"] = Field(
        "auto", description="who places the object and reacts to pointing: 'auto' = scripted on simulated backends, the person at the keyboard on the lab's; a person on a simulated backend is a rehearsal of the lab's session (ours)"
    )
    watch: Literal["ask", "hold"] = Field(
        "ask", description="person: 'ask' after each attempt whether the arm points, or 'hold' each pose hold_s and take Enter as 'it points' (ours)"
    )
    hold_s: float = Field(1.0, gt=0.0, le=60.0, description="person, watch = 'hold': each attempt's pose is held this long, s (ours)")


class RecordConfig(Strict):
    """What a run keeps beside its metrics: `DIR/session.mcap` and the figures (ours). It never
    changes what the run does, so it is left out of the config hash: a run may be resumed with
    recording or figures switched on or off."""

    enabled: bool = Field(True, description="record the session to DIR/session.mcap (a resume adds session-2.mcap, ...) (ours)")
    # 10, not 1: a kept frame must be whole (the arm's links too), and in the sim a whole
    # frame costs ~12x a look's own frame (only the tiles under the balls), so keeping every
    # frame made recording cost more than the camera; one in ten costs about what a look does.
    frame_stride: int = Field(20, ge=1, le=10000, description="keep every this many camera frames the vision used as JPEG (whole frames, the first one kept); detections are kept for all (ours)")
    jpeg_quality: int = Field(75, ge=1, le=100, description="JPEG quality of the kept frames, 1-100 (ours)")
    # Off for many runs that nobody will look at one by one (a sweep's, a test's): drawing them
    # is about a second a run, more than a short run's learning.
    figures: bool = Field(True, description="draw DIR/figures/*.png once the run has learned; `pointing plots DIR` draws them at any time (ours)")


class Config(Strict):
    backend: str = Field("sim", description=" | ".join(BACKENDS))
    seed: int = Field(0, ge=0, lt=2**32, description="seeds the world, the learner and the demonstrator")
    arm: ArmConfig = ArmConfig()
    safety: SafetyConfig = SafetyConfig()
    camera: CameraConfig = CameraConfig()
    vision: VisionConfig = VisionConfig()
    rest: RestConfig = RestConfig()
    pointing: PointingConfig = PointingConfig()
    learner: LearnerConfig = LearnerConfig()
    evaluation: EvaluationConfig = EvaluationConfig()
    record: RecordConfig = RecordConfig()
    demonstrator: DemonstratorConfig = DemonstratorConfig()
    # Per-backend sections ([sim], [can], [serial]) are checked by their backends' own models:
    # every section the file has, and the configured backend's even when it has none. Whole
    # from construction (the configured backend's at its defaults); only `_with_sections`
    # replaces them, with the sections of the data `load` or `derive` resolves.
    _backend_sections: dict[str, pydantic.BaseModel] = PrivateAttr(default_factory=dict)

    def model_post_init(self, context: Any, /) -> None:
        # Here and not on first read: a property that filled them in would change
        # `as_dict(config)` by being read.
        section = backend(self.backend).section
        self._backend_sections = {section: _section_model(section)()}

    @field_validator("backend")
    @classmethod
    def _known_backend(cls, v: str) -> str:
        if v not in BACKENDS:
            raise ValueError(f"no such backend {v!r}; allowed: {', '.join(BACKENDS)}")
        return v

    @property
    def backend_options(self) -> pydantic.BaseModel:
        """The configured backend's own section: the file's, validated when the config was
        loaded, or its defaults."""
        return self._backend_sections[backend(self.backend).section]

    @model_validator(mode="after")
    def _box_in_image(self) -> Config:
        box = self.learner.input_box_px
        if box and (box[0] < 0 or box[1] < 0 or box[2] > self.camera.width_px or box[3] > self.camera.height_px):
            raise ValueError(
                f"learner.input_box_px: {box} must lie inside the "
                f"{self.camera.width_px} x {self.camera.height_px} image"
            )
        return self

    @model_validator(mode="after")
    def _demonstrator_exists(self) -> Config:
        if self.demonstrator.kind == "scripted" and not BACKENDS[self.backend].simulated:
            simulated = ", ".join(name for name, d in BACKENDS.items() if d.simulated)
            raise ValueError(f"demonstrator.kind: 'scripted' needs a simulated world ({simulated}); on the "
                             f"{self.backend} backend a person is the demonstrator ('person' or 'auto')")
        if self.evaluation.method == "truth" and not BACKENDS[self.backend].simulated:
            raise ValueError(f"evaluation.method: 'truth' needs a backend that knows where the object truly is; "
                             f"the {self.backend} backend has only its camera ('camera' or 'auto')")
        return self

    @model_validator(mode="after")
    def _rest_inside(self) -> Config:
        for name, value in zip(("j1", "j2"), self.rest.pose_deg):
            lo, hi = getattr(self.arm.limits_deg, name)
            if not lo <= value <= hi:
                raise ValueError(f"rest.pose_deg: {name} = {value:g} deg lies outside "
                                 f"arm.limits_deg.{name} [{lo:g}, {hi:g}]")
        return self


# --- building the plain objects the core uses ---------------------------------------------


@dataclass(frozen=True)
class SiValues:
    """Every config value the core takes in SI, converted here and nowhere else: the
    file's degrees as radians (rates in rad/s). Lengths (m), times (s) and pixels are
    taken as the file gives them."""

    joint_limits: tuple[JointLimits, ...]  # J1, J2
    held: dict[str, float]
    max_speed: float  # rad/s
    arrival_tolerance: float
    hold_tolerance: float
    angle_tolerance: float
    joint_step: float  # the attempt module's step, and how near straight a pointing elbow must be
    rest_pose: tuple[float, float]
    at_limit: float  # a joint this near a limit is a censored target


def in_si(config: Config) -> SiValues:
    rad = math.radians
    lim, s = config.arm.limits_deg, config.safety
    return SiValues(
        joint_limits=tuple(JointLimits(rad(a), rad(b)) for a, b in (lim.j1, lim.j2)),
        held={k: rad(v) for k, v in config.arm.held_deg.items()},
        max_speed=rad(s.max_speed_deg_s),
        arrival_tolerance=rad(s.arrival_tolerance_deg),
        hold_tolerance=rad(s.hold_tolerance_deg),
        angle_tolerance=rad(config.pointing.angle_tolerance_deg),
        joint_step=rad(config.pointing.step_deg),
        rest_pose=(rad(config.rest.pose_deg[0]), rad(config.rest.pose_deg[1])),
        at_limit=rad(config.learner.at_limit_deg),
    )


def arm_spec(config: Config) -> ArmSpec:
    si = in_si(config)
    return ArmSpec(
        joint_names=("j1", "j2"),
        link_lengths=config.arm.link_lengths_m,
        limits=si.joint_limits,
        held=si.held,
        plane_height=config.arm.plane_height_m,
    )


def has_person(config: Config) -> bool:
    """Whether a person at the keyboard is the demonstrator (on a simulated backend: a rehearsal)."""
    kind = config.demonstrator.kind
    return kind == "person" or (kind == "auto" and not BACKENDS[config.backend].simulated)


def evaluation_method(config: Config) -> str:
    """'truth' or 'camera': `auto` is truth only where the world is simulated and nobody
    rehearses, since in a rehearsal nothing of the simulator's truth may judge the session."""
    method = config.evaluation.method
    if method != "auto":
        return method
    return "truth" if BACKENDS[config.backend].simulated and not has_person(config) else "camera"


def robot_spec(config: Config) -> RobotSpec:
    s, si = config.safety, in_si(config)
    arm = arm_spec(config)
    return RobotSpec(
        arm=arm,
        safety=SafetySpec(
            max_speed=si.max_speed,
            watchdog_timeout=s.watchdog_s,
            control_period=s.control_period_s,
            move_timeout=s.move_timeout_s,
            arrival_tolerance=si.arrival_tolerance,
            hold_tolerance=si.hold_tolerance,
        ),
        camera=CameraSpec(config.camera.width_px, config.camera.height_px, config.camera.max_frame_age_s),
        pointing=PointingCriterion(
            arm,
            eye_offset=config.pointing.eye_offset_m,
            angle_tolerance=si.angle_tolerance,
            straight_tolerance=si.joint_step,
        ),
        rest_pose=si.rest_pose,
        seed=config.seed,
        person=PersonSpec(config.demonstrator.watch, config.demonstrator.hold_s) if has_person(config) else None,
    )


# --- files ----------------------------------------------------------------------------------


# Keys an earlier build wrote into every run directory's config.toml, with the only value
# they could take there without changing what this build does. The Kalman tracking they
# configured was measured and removed; a run recorded with them at these values resumes.
RETIRED_KEYS: dict[tuple[str, str], float] = {
    ("vision", "gate_px"): 60.0,
    ("vision", "process_noise_px"): 4.0,
    ("vision", "measurement_noise_px"): 0.5,
}


def load(path: Path | None, overrides: dict[str, Any] | None = None, *, recorded: bool = False) -> Config:
    """Read and validate a config file (None: the defaults), then apply CLI overrides; the
    configured backend's section is validated with it (`Config.backend_options`).
    `recorded`: the file is a run directory's own record, which may hold retired keys."""
    source = str(path) if path is not None else "defaults"
    data: dict[str, Any] = read_toml(Path(path)) if path is not None else {}
    if recorded:
        _drop_retired(data, source)
    data.update({k: v for k, v in (overrides or {}).items() if v is not None})
    config = _resolved(data, source)
    if not recorded:  # a run's record ran as it ran (at 240 Hz before this check): it resumes and replays so
        _control_period_in_steps(config, source)
    return config


def _drop_retired(data: dict[str, Any], source: str) -> None:
    for (table, key), value in RETIRED_KEYS.items():
        section = data.get(table)
        if isinstance(section, dict) and key in section:
            if section[key] != value:
                raise ConfigError(source, f"{table}.{key}", f"= {section[key]!r} was recorded by an earlier build "
                                  "and this build no longer has it (only the old default "
                                  f"{value:g} can be resumed here)")
            del section[key]


def derive(config: Config, changes: Mapping[str, Any], source: str) -> Config:
    """`config` with `changes` in place of its values (a flag, a calibration, a replay's file).

    `changes` is a nested, partial mapping in the form of `as_dict`, top-level tables and
    backend sections alike (`{"learner": {"episodes": 3}}`, `{"sim": {"dynamixel": {...}}}`).
    It is merged table by table into everything `config` resolved, so what it leaves out keeps
    its value and its part of `config_hash`, and the whole is validated as `load` validates a
    file: each backend section by its own model, the configured backend's required keys, and
    the control period against a simulated world's physics rate when the changes alter either
    (a recorded run that ran off the steps keeps running as it ran).

    Raises ConfigError naming `source` and the first field the changed values make invalid.
    """
    derived = _resolved(_laid_over(as_dict(config), changes, Config), source)
    if _timing(derived) != _timing(config):
        _control_period_in_steps(derived, source)
    return derived


def _resolved(data: dict[str, Any], source: str) -> Config:
    """A config from a file's tables (changed in place: the backend sections are taken out)."""
    sections = _pop_backend_sections(data, source)
    return _with_sections(validate(Config, data, source), sections, source)


def _laid_over(base: Any, change: Any, model: type[pydantic.BaseModel] | None) -> Any:
    """`change` over `base`: a table merged key by key into the table it changes, anything
    else in its place. A table that names another variant of a union (a file camera for a USB
    one) replaces the old table whole, as the other variant's keys do not belong to it."""
    if not isinstance(change, Mapping):
        return change
    merged = dict(base) if isinstance(base, dict) else {}
    for key, value in change.items():
        field, table_model = _part(model, key)
        here = None if _other_variant(field, merged.get(key), value) else merged.get(key)
        merged[key] = _laid_over(here, value, table_model)
    return merged


def _part(
    model: type[pydantic.BaseModel] | None, key: str
) -> tuple[FieldInfo | None, type[pydantic.BaseModel] | None]:
    """The field `key` of `model` and the model of the table it holds; a backend section is
    the config's table of its own model. None where the schema says nothing more (a union, a
    free-form table, a key it does not have, which validation then refuses)."""
    if model is Config and key in BACKEND_SECTIONS:
        return None, _section_model(key)
    field = None if model is None else model.model_fields.get(key)
    annotation = None if field is None else field.annotation
    return field, annotation if isclass(annotation) and issubclass(annotation, pydantic.BaseModel) else None


def _other_variant(field: FieldInfo | None, base: Any, change: Any) -> bool:
    tag = None if field is None else field.discriminator
    return (isinstance(tag, str) and isinstance(base, dict) and isinstance(change, Mapping)
            and tag in change and change[tag] != base.get(tag))


def _timing(config: Config) -> tuple[float, dict[str, int]]:
    """What `_control_period_in_steps` checks: the control period and the physics rates."""
    rates = {name: hz for name, options in config._backend_sections.items()
             if (hz := getattr(options, "physics_hz", None)) is not None}
    return config.safety.control_period_s, rates


def _with_sections(config: Config, sections: dict[str, dict[str, Any]], source: str) -> Config:
    """Every backend section the file has, and the configured backend's even when the file
    leaves it out, validated by its own model."""
    wanted = dict.fromkeys([*sections, backend(config.backend).section])
    config._backend_sections = {
        name: validate(_section_model(name), sections.get(name, {}), source, prefix=name) for name in wanted
    }
    # A key with no default that the configured backend cannot open without (the serial port).
    section = backend(config.backend).section
    unset = getattr(config._backend_sections[section], "unset_required", None)
    for key, why in (unset() if callable(unset) else {}).items():
        raise ConfigError(source, f"{section}.{key}", why)
    return config


def _control_period_in_steps(config: Config, source: str) -> None:
    """Refuses a simulated world that cannot keep the control period: its clock waits in
    whole physics steps, so 0.01 s at 240 Hz was 2 steps and the loop ran at 120 Hz."""
    for name, options in config._backend_sections.items():
        hz = getattr(options, "physics_hz", None)
        if hz is None:
            continue
        period = config.safety.control_period_s
        steps = hz * period
        if round(steps) < 1 or not math.isclose(steps, round(steps), rel_tol=1e-9, abs_tol=1e-9):
            raise ConfigError(source, f"{name}.physics_hz", f"= {hz} with safety.control_period_s = {period:g} "
                              f"is {steps:g} physics steps per control period; make it a whole number "
                              f"(e.g. {name}.physics_hz = {round(2 / period)} for {period:g} s)")


def _section_model(section: str) -> type[pydantic.BaseModel]:
    """The options model of a config section; the backends that share a section share it."""
    return next(d for d in BACKENDS.values() if d.section == section).options_model


def section_defaults() -> dict[str, pydantic.BaseModel]:
    """Every backend section at its defaults, for `config --defaults`."""
    return {name: _section_model(name)() for name in BACKEND_SECTIONS}


def as_dict(config: Config) -> dict[str, Any]:
    """Everything the file said, resolved (the backend sections too): the recordable form.
    An unset value (None) is left out, as TOML has no null; read back, it is unset again."""
    data = config.model_dump(mode="json", exclude_none=True)
    data.update({name: options.model_dump(mode="json", exclude_none=True)
                 for name, options in config._backend_sections.items()})
    return data


def _pop_backend_sections(data: dict[str, Any], source: str) -> dict[str, dict[str, Any]]:
    sections = {}
    for name in BACKEND_SECTIONS:
        if name in data:
            value = data.pop(name)
            if not isinstance(value, dict):
                raise ConfigError(source, name, f"must be a table [{name}], got {type(value).__name__}")
            sections[name] = value
    return sections


# Defaults a later build changed, with the value earlier builds had: a run recorded by one of
# them holds that value (its config.toml is resolved), which is no longer a default here.
FORMER_DEFAULTS: dict[tuple[str, str], Any] = {
    ("learner", "at_limit_applies"): "all",  # departure 11
}


def config_hash(config: Config) -> str:
    """Hash of what the config sets away from the defaults: a later version that adds a key
    with a default that keeps the old behaviour leaves the hashes of old runs as they were,
    so they can still be resumed and evaluated. `[record]` is left out: what is kept of a
    session does not change the session."""
    return _hash(_changed_from_defaults(config))


def accepted_hashes(config: Config) -> tuple[str, ...]:
    """The hashes a checkpoint of `config` may carry: `config_hash`, and those the builds
    before a default changed (`FORMER_DEFAULTS`) gave the same values: a value that was then
    the default left out, and today's default, which was then a value set, in (for the builds
    that had the key) or out (for those before it). A run recorded by such a build resumes,
    is evaluated and replays here."""
    data = _changed_from_defaults(config)
    before = copy.deepcopy(data)  # the same values, as those builds' defaults leave them
    for (table, key), value in FORMER_DEFAULTS.items():
        section = before.get(table, {})
        if section.get(key) == value:
            del section[key]
            if not section:
                before.pop(table, None)
    with_today = copy.deepcopy(before)
    for table, key in FORMER_DEFAULTS:
        if key not in data.get(table, {}):  # at today's default, a value set for those builds
            with_today.setdefault(table, {})[key] = getattr(getattr(config, table), key)
    return tuple(dict.fromkeys(_hash(d) for d in (data, before, with_today)))


def _changed_from_defaults(config: Config) -> dict[str, Any]:
    data = config.model_dump(mode="json", exclude_defaults=True, exclude={"record"})
    for name, options in config._backend_sections.items():
        changed = options.model_dump(mode="json", exclude_defaults=True)
        if changed:
            data[name] = changed
    return data


def _hash(data: dict[str, Any]) -> str:
    canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()
