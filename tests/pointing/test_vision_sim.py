"""Vision against the PyBullet world's ground truth: rendered frames, projected true centres."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest

from hal.geometry import elbow, forward
from hal.registry import Robot, RobotSpec, open_robot
from pointing.perception.vision import check_cover, detect
from pointing.setup.build_vision import vision_params
from pointing.setup.config import load, robot_spec
from sim_backend.options import Options

POSES = 200
MAX_ERROR_PX = 2.0
CLEARANCE_M = 0.03  # from the object's edge to the arm's links and fingertip ball
LINK_HALF_WIDTH_M = 0.005


@pytest.fixture(scope="module")
def sim() -> Iterator[tuple[Robot, RobotSpec, Options]]:
    cfg = load(None)
    spec = robot_spec(cfg)
    options = cfg.backend_options
    robot = open_robot("sim", spec, options)
    try:
        robot.arm.configure()
        robot.arm.activate()
        robot.camera.configure()
        yield robot, spec, options
    finally:
        robot.close()


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


class _Truth:
    """Where the world says the balls' centres are, in pixels, and the image scale there."""

    def __init__(self, robot: Robot, spec: RobotSpec, options: Options) -> None:
        self.world = robot.world
        self.plane_height = spec.arm.plane_height
        self.object_radius = options.object_radius_m
        self.fingertip_radius = options.fingertip_radius_m

    def px(self, xy: np.ndarray, height: float) -> np.ndarray:
        return np.asarray(self.world.project(np.asarray(xy, dtype=float), height=height), dtype=float)

    def px_per_m(self, xy: np.ndarray, height: float) -> float:
        step = self.px(np.asarray(xy) + [0.01, 0.0], height) - self.px(xy, height)
        return float(np.linalg.norm(step)) / 0.01

    def hand_px(self) -> np.ndarray:
        return self.px(self.world.fingertip_xy(), self.plane_height)

    def object_px(self) -> np.ndarray:
        return self.px(self.world.object_xy(), self.object_radius)

    def inverse_at(self, uv: np.ndarray, height: float) -> np.ndarray:
        """The table point whose projection at `height` is `uv`: the camera looks straight
        down, so at a fixed height the projection is affine in (x, y)."""
        origin = self.px(np.zeros(2), height)
        basis = np.column_stack([self.px(np.array(e), height) - origin for e in ((1.0, 0.0), (0.0, 1.0))])
        return np.linalg.solve(basis, np.asarray(uv, dtype=float) - origin)


def _clear_of_arm(truth: _Truth, spec: RobotSpec, joints: np.ndarray, xy: np.ndarray, width: int,
                  height: int) -> bool:
    """The object lies wholly in the image and, as the camera sees it, clear of the arm."""
    obj_r, tip_r = truth.object_radius, truth.fingertip_radius
    obj = truth.px(xy, obj_r)
    scale = truth.px_per_m(xy, obj_r)
    margin = obj_r * scale + 2.0
    if not (margin <= obj[0] <= width - 1 - margin and margin <= obj[1] <= height - 1 - margin):
        return False
    h = truth.plane_height
    links = (np.zeros(2), elbow(spec.arm, joints), forward(spec.arm, joints))
    shoulder, knee, tip = (truth.px(p, h) for p in links)
    link_gap = (obj_r + LINK_HALF_WIDTH_M + CLEARANCE_M) * scale
    tip_gap = (obj_r + tip_r + CLEARANCE_M) * scale
    return (
        _segment_distance(obj, shoulder, knee) > link_gap
        and _segment_distance(obj, knee, tip) > link_gap
        and float(np.linalg.norm(obj - tip)) > tip_gap
    )


def _random_pose(rng: np.random.Generator, spec: RobotSpec) -> np.ndarray:
    return np.array([rng.uniform(lim.lower, lim.upper) for lim in spec.arm.limits])


def test_balls_found_at_projected_truth_over_random_poses(sim: tuple[Robot, RobotSpec, Options]) -> None:
    robot, spec, options = sim
    truth = _Truth(robot, spec, options)
    params = vision_params(load(None))
    rng = np.random.default_rng(2014)
    hand_errors, object_errors = [], []
    for _ in range(POSES):
        joints = _random_pose(rng, spec)
        robot.arm.move_to(joints)
        reached = robot.arm.read().positions
        while True:
            xy = rng.uniform([-0.45, 0.03], [0.45, 0.50])
            if _clear_of_arm(truth, spec, reached, xy, spec.camera.width, spec.camera.height):
                break
        truth.world.place_object(xy)
        frame = robot.camera.read()
        assert (frame.width, frame.height) == (640, 480)
        found = detect(frame.image, params)
        assert found.hand is not None, f"fingertip not found at joints {np.degrees(reached)} deg"
        assert found.object is not None, f"object not found at {xy} m, joints {np.degrees(reached)} deg"
        assert (found.hand_regions, found.object_regions) == (1, 1)
        hand_errors.append(math.dist(found.hand.centre, truth.hand_px()))
        object_errors.append(math.dist(found.object.centre, truth.object_px()))
    summary = (
        f"hand error mean {np.mean(hand_errors):.3f} max {np.max(hand_errors):.3f} px; "
        f"object error mean {np.mean(object_errors):.3f} max {np.max(object_errors):.3f} px"
    )
    print(summary)
    assert max(hand_errors) <= MAX_ERROR_PX, summary
    assert max(object_errors) <= MAX_ERROR_PX, summary


def test_object_hidden_under_the_fingertip_is_captured(sim: tuple[Robot, RobotSpec, Options]) -> None:
    robot, spec, options = sim
    truth = _Truth(robot, spec, options)
    params = vision_params(load(None))
    capture_pose = np.radians([70.0, 120.0])
    tip_px = truth.px(forward(spec.arm, capture_pose), truth.plane_height)
    # The object where the camera's line of sight through the fingertip's centre meets it.
    truth.world.place_object(truth.inverse_at(tip_px, truth.object_radius))
    robot.arm.move_to(np.radians([105.0, 70.0]))
    before = detect(robot.camera.read().image, params)
    assert before.object is not None and before.hand is not None
    robot.arm.move_to(capture_pose)
    after = detect(robot.camera.read().image, params)
    assert after.hand is not None
    assert after.object is None, "the fingertip ball should hide the smaller object"
    result = check_cover(before, after, params.cover_threshold_px)
    assert result.covered and result.how == "captured"
    assert result.distance_px < params.cover_threshold_px
