"""Where a pointing pattern is replayed: the line from the eye through the hand, or from the
hand through the object; and where the learner finds the eye's pixel."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from hal.config_schema import ConfigError
from hal.geometry import PointingCriterion, forward
from pointing.run.experiment import pointing_line
from pointing.run.runner import open_backend
from pointing.setup.camera_model import eye_px, workspace_box_px
from pointing.setup.config import load, robot_spec

SPAN = (0.5, 2.0)


def test_from_the_eye_the_samples_lie_on_the_gestures_own_line() -> None:
    eye, hand = np.array([100.0, 400.0]), np.array([300.0, 300.0])
    target = np.array([340.0, 300.0])  # off the eye-hand line: the demonstrator's window let it pass
    points = pointing_line(hand, target, eye, SPAN, 4)
    sight = (hand - eye) / np.hypot(*(hand - eye))
    for point, scale in zip(points, np.linspace(*SPAN, 4)):
        offset = point - hand
        assert abs(sight[0] * offset[1] - sight[1] * offset[0]) < 1e-9  # on the line
        assert offset @ sight > 0  # past the hand, away from the eye
        assert math.isclose(np.hypot(*offset), scale * 40.0)  # as far out as the object's distance says


def test_without_an_eye_the_samples_lie_on_the_hand_object_line() -> None:
    hand, target = np.array([300.0, 300.0]), np.array([340.0, 330.0])
    points = pointing_line(hand, target, None, SPAN, 4)
    assert np.allclose(points, [hand + s * (target - hand) for s in (0.5, 1.0, 1.5, 2.0)])
    assert pointing_line(hand, target, None, SPAN, 0) == []


def test_the_eye_line_carries_no_bias_where_the_object_line_does() -> None:
    """On the sim's own geometry: a straight gesture 2 degrees off its object, replayed along
    both lines, judged by the pointing criterion at each replayed point."""
    config = load(None)
    criterion: PointingCriterion = robot_spec(config).pointing
    with open_backend(config) as robot:
        truth, arm = robot.truth, robot.arm.spec
        target = np.array([0.05, 0.45])
        ideal = criterion.pointing_pose(target)
        assert ideal is not None
        gesture = ideal + np.radians([2.0, 0.0])
        hand_px = truth.project(forward(arm, gesture), arm.plane_height)
        target_px = truth.project(target, arm.plane_height)
        off = math.degrees(criterion.angle_error(gesture, target))
        errors = {}
        for name, eye in (("eye", eye_px(config, robot)), ("object", None)):
            points = pointing_line(hand_px, target_px, eye, SPAN, 4)
            table = [_unproject(truth, p, arm.plane_height) for p in points]
            errors[name] = [math.degrees(criterion.angle_error(gesture, t)) for t in table]
    assert max(errors["eye"]) < 0.05
    assert off > 0.5 and math.isclose(errors["object"][1], off, abs_tol=0.05)  # s = 1: the object itself
    assert errors["object"][3] > errors["object"][2] > errors["object"][1]  # and it grows past the object


def _unproject(truth, pixel: np.ndarray, height: float) -> np.ndarray:
    """The point at `height` that the camera shows at `pixel`: looking straight down, the
    camera maps each height's plane affinely, so three projections give the whole map."""
    origin = truth.project(np.zeros(2), height)
    axes = np.column_stack([truth.project(e, height) - origin for e in np.eye(2)])
    return np.linalg.solve(axes, np.asarray(pixel, dtype=float) - origin)


def test_eye_pixel_comes_from_the_config_the_camera_or_nowhere() -> None:
    config = load(None, {"learner": {"eye_px": [12.5, 470.0]}})
    assert eye_px(config, SimpleNamespace(truth=None)) == (12.5, 470.0)
    assert eye_px(load(None, {"learner": {"line_through": "object"}}), SimpleNamespace(truth=None)) is None
    with pytest.raises(ConfigError, match="learner.eye_px"):
        eye_px(load(None), SimpleNamespace(truth=None))
    with pytest.raises(ConfigError, match="learner.input_box_px"):  # the box, the same way
        workspace_box_px(load(None), SimpleNamespace(truth=None))


@pytest.mark.parametrize("bad", [[1.0], [1.0, 2.0, 3.0], [float("nan"), 1.0]])
def test_a_bad_eye_pixel_is_refused_naming_the_field(bad, tmp_path) -> None:
    path = tmp_path / "pointing.toml"
    path.write_text(f"[learner]\neye_px = [{', '.join(repr(v) for v in bad)}]\n")
    with pytest.raises(ConfigError, match="eye_px"):
        load(path)
