"""Builds the learner's plain parts from the validated config (the only place they meet)."""

from __future__ import annotations

import numpy as np

from pointing.learner.attempt import AttemptPolicy
from pointing.learner.habituation import Habituation, Saturation
from pointing.learner.mran import MRAN
from pointing.learner.parts import Learner, LearnerParams
from pointing.learner.sensorimotor import SensorimotorMap
from pointing.setup.config import Config, in_si


def joint_limits(config: Config) -> list[tuple[float, float]]:
    """(lower, upper) per joint, rad."""
    return [(lim.lower, lim.upper) for lim in in_si(config).joint_limits]


def build_learner(config: Config, input_box_px: tuple[float, float, float, float]) -> Learner:
    ln = config.learner
    sensorimotor = SensorimotorMap(MRAN(**ln.mran.model_dump()), input_box_px, joint_limits(config))
    a = ln.attempt
    policy = AttemptPolicy(step_rad=in_si(config).joint_step, eta=a.eta, gamma=a.gamma, t_low=a.t_low,
                           t_high=a.t_high, sectors=a.sectors, ring_edges_px=a.ring_edges_px,
                           q_initial=a.q_initial, executable_only=a.executable_only)
    h = ln.habituation
    return Learner(sensorimotor, policy, Habituation(h.tau, h.alpha, h.g0), Saturation(h.phi, h.psi, h.epsilon))


def learner_params(config: Config, eye_px: tuple[float, float] | None) -> LearnerParams:
    """`eye_px`: where the pointing line starts (`pointing.setup.camera_model.eye_px`), None for the hand."""
    ln, si = config.learner, in_si(config)
    return LearnerParams(
        episodes=ln.episodes,
        max_attempts=ln.max_attempts_per_episode,
        max_stimuli=ln.max_stimuli_per_stage,
        replay_passes=ln.replay_passes,
        reach_replay_passes=ln.reach_replay_passes,
        reach_refine_passes=ln.reach_refine_passes,
        reach_replay_growth=ln.reach_replay_growth,
        rehearsal_per_pattern=ln.rehearsal_per_pattern,
        line_samples=ln.line_samples,
        line_span=ln.line_span,
        eye_px=eye_px,
        babbling_novelty=ln.babbling_novelty,
        checkpoint_every=ln.checkpoint_every,
        cover_threshold_px=config.vision.cover_threshold_px,
        partly_hidden=config.vision.partly_hidden,
        rest_pose=si.rest_pose,
        rest_radius_px=config.rest.radius_px,
        rehearsal_nearest=ln.rehearsal_nearest,
        at_limit=si.at_limit,
        keep_pattern=ln.keep_pattern,
        at_limit_applies=ln.at_limit_applies,
        replay_until=ln.replay_until,
        replay_max_passes=ln.replay_max_passes,
        straight_elbow=ln.straight_elbow,
        # The demonstrator's window, in joints: J1 as the angle at the eye, the elbow one step.
        replay_window=(si.angle_tolerance,) + (si.joint_step,) * (len(si.joint_limits) - 1),
    )


def learner_rng(seed: int) -> np.random.Generator:
    # A stream of its own: the world and the demonstrator draw from the same seed elsewhere.
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1,)))
