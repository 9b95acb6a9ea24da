"""What the learner must know of its camera, in pixels: the MRAN's input box (the reachable
workspace as the camera sees it) and where its eye point appears.

docs/ARCHITECTURE.md maps the workspace box to [-1, 1]; only with that scaling do the paper's growth
thresholds give its neuron counts. The box comes from the config or the calibration when
given; on a backend that knows its own camera (the sim) it is measured from the arm's
kinematics, and a real arm without a calibrated box is refused rather than guessed. The eye
point the same way: from the config or the calibration, else projected by the sim's camera
into the arm's plane (where the workspace fit of the wizard puts it too).
"""

from __future__ import annotations

import numpy as np

from hal.config_schema import ConfigError
from hal.geometry import forward
from hal.registry import Robot
from hal.truth import GroundTruth
from pointing.setup.config import Config


def workspace_box_px(config: Config, robot: Robot, grid: int = 61) -> tuple[float, float, float, float]:
    box = config.learner.input_box_px
    if box:
        return (box[0], box[1], box[2], box[3])
    truth = _truth(config, robot, "learner.input_box_px", "the box (x_min, y_min, x_max, y_max in px)")
    arm = robot.arm.spec
    axes = [np.linspace(lim.lower, lim.upper, grid) for lim in arm.limits]
    joints = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=-1)
    pixels = np.array([truth.project(xy, arm.plane_height) for xy in forward(arm, joints)])
    low, high = pixels.min(axis=0), pixels.max(axis=0)
    return (float(low[0]), float(low[1]), float(high[0]), float(high[1]))


def eye_px(config: Config, robot: Robot) -> tuple[float, float] | None:
    """The eye point's pixel, when the pointing line runs from the eye (None otherwise)."""
    if config.learner.line_through != "eye":
        return None
    if config.learner.eye_px:
        u, v = config.learner.eye_px
        return (u, v)
    truth = _truth(config, robot, "learner.eye_px", "the eye's pixel [u, v]")
    u, v = truth.project(np.array([-config.pointing.eye_offset_m, 0.0]), robot.arm.spec.plane_height)
    return (float(u), float(v))


def _truth(config: Config, robot: Robot, field: str, what: str) -> GroundTruth:
    """The backend's camera model, or a refusal naming the config field to set instead."""
    if robot.truth is None:
        raise ConfigError("config", field, f"the {config.backend} backend cannot measure it from its camera; "
                          f"set {what} or run `pointing calibrate` (workspace and eye steps)")
    return robot.truth
