"""`pointing evaluate`: what the run learned, tested on fresh targets with its own seed.

Only the MRAN's direct output is used: no attempts, no demonstrator help. Pointing is
judged with the same criterion the demonstrator uses, on where the object truly is, so it
needs a backend that knows that (the sim and the emulated backends).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from hal.config_schema import ConfigError
from hal.demonstrator import Placement
from hal.errors import DeviceFault
from hal.truth import FaultDrills
from pointing.learner.sensorimotor import SensorimotorMap
from pointing.perception.percept import Eyes
from pointing.perception.vision import Segmenter, check_cover
from pointing.run.runner import open_backend, start_devices
from pointing.setup.build_vision import vision_params
from pointing.setup.config import Config, robot_spec


def _summary(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"mean": None, "p95": None}
    return {"mean": round(float(np.mean(values)), 4), "p95": round(float(np.percentile(values, 95)), 4)}


def evaluate(
    config: Config,
    sensorimotor: SensorimotorMap,
    *,
    seed: int,
    reach_targets: int,
    point_targets: int,
    on_target: Callable[[], None] | None = None,
) -> dict[str, Any]:
    eval_config = config.model_copy(update={"seed": seed})
    robot = open_backend(eval_config)
    if robot.truth is None:
        robot.close()
        raise ConfigError("--backend", config.backend,
                          "evaluation needs a backend that knows where the object truly is (sim, can-emu, serial-emu)")
    if isinstance(robot.truth, FaultDrills):
        # An emulated line's noise changes what is retried, not where the arm goes; drawn from
        # the seed, a reply lost in the evaluation would be lost again on every resume.
        robot.truth.fresh_noise()
    criterion = robot_spec(config).pointing
    threshold = config.vision.cover_threshold_px
    errors, covered, angles, points = [], [], [], []
    try:
        start_devices(robot)
        eyes = Eyes(robot.camera, Segmenter(vision_params(config)), config.camera.max_frame_age_s)
        for _ in range(reach_targets):
            robot.demonstrator.place(Placement.IN_REACH)
            before = eyes.find_object("for an evaluation reach")
            robot.arm.move_to(sensorimotor.predict(before.object_px))
            after = eyes.look()
            cover = check_cover(before.detections, after.detections, threshold)
            covered.append(cover.covered)
            if after.hand_px is not None:
                errors.append(float(np.hypot(*(after.hand_px - before.object_px))))
            if on_target:
                on_target()
        for _ in range(point_targets):
            robot.demonstrator.place(Placement.OUT_OF_REACH)
            sight = eyes.find_object("for an evaluation pointing")
            joints = robot.arm.move_to(sensorimotor.predict(sight.object_px)).state.positions
            truth = robot.truth.object_xy()
            if truth is None:  # the demonstrator just placed it: a world without it is broken
                raise DeviceFault(config.backend, "the simulated world lost the object it had just placed")
            points.append(criterion.points_at(joints, truth))
            angles.append(math.degrees(criterion.angle_error(joints, truth)))
            if on_target:
                on_target()
    finally:
        robot.close()
    return {
        "reach_error_px": _summary(errors),
        "reach_success_rate": round(float(np.mean(covered)), 4) if covered else None,
        "pointing_success_rate": round(float(np.mean(points)), 4) if points else None,
        "pointing_angle_error_deg": _summary(angles),
        "n_reach": reach_targets,
        "n_point": point_targets,
        "seed": seed,
    }
