"""The camera evaluation's fresh targets: table spots a person can find with a ruler, drawn
from the evaluation's own seed, within reach or beyond it where a pointing pose exists, in
the camera's view and clear of the arm at rest (where it waits while the person places)."""

from __future__ import annotations

import math

import numpy as np

from hal.config_schema import ConfigError
from hal.demonstrator import Spot
from hal.geometry import area_uniform_joints, beyond_hand, clearance, forward, reachable, straight_pose
from hal.registry import RobotSpec
from pointing.perception.table_view import TableView

TRIES = 10_000
REACH_MARGIN = math.radians(3.0)  # in-reach spots keep off the very limits, as the scripted ones do
POINT_MARGIN = math.radians(2.0)  # pointing poses keep this far inside J1's limits
EDGE_PX = 20.0  # a spot's object stays this far inside the image
CLEAR_OF_HAND_M, CLEAR_OF_LINKS_M = 0.05, 0.035  # from the arm at rest, seen from above
RULER_M = 0.001  # spots are told, and placed, to the millimetre


def fresh_spots(test: str, count: int, rng: np.random.Generator, spec: RobotSpec, view: TableView,
                image_px: tuple[int, int], beyond_m: tuple[float, float]) -> list[Spot]:
    """`count` spots for `test` ("reach" or "point"). Raises ConfigError naming the key to
    change when the arm, the camera and `beyond_m` leave no such spot."""
    draw = _in_reach if test == "reach" else _out_of_reach
    spots = []
    for index in range(1, count + 1):
        for _ in range(TRIES):
            xy = draw(spec, rng, beyond_m)
            if xy is not None and _seen(view, xy, image_px) and _clear(spec, xy):
                spots.append(Spot((float(xy[0]), float(xy[1])), "reach" if test == "reach" else "point", index, count))
                break
        else:
            key = "arm.limits_deg" if test == "reach" else "evaluation.beyond_hand_m"
            raise ConfigError("config", key, f"no {'reachable' if test == 'reach' else 'out-of-reach'} spot in the "
                              f"camera's view and clear of the resting arm after {TRIES} tries")
    return spots


def _in_reach(spec: RobotSpec, rng: np.random.Generator, beyond_m: tuple[float, float]) -> np.ndarray | None:
    arm = spec.arm
    q = area_uniform_joints(arm, rng, min(REACH_MARGIN, arm.limits[0].span / 4, arm.limits[1].span / 4))
    if q is None:
        return None
    xy = np.round(forward(arm, q) / RULER_M) * RULER_M
    return xy if reachable(arm, xy) else None


def _out_of_reach(spec: RobotSpec, rng: np.random.Generator, beyond_m: tuple[float, float]) -> np.ndarray | None:
    criterion, j1 = spec.pointing, spec.arm.limits[0]
    m = min(POINT_MARGIN, j1.span / 4)
    pose = straight_pose(spec.arm, rng.uniform(j1.lower + m, j1.upper - m))
    xy = np.round(beyond_hand(criterion, pose, rng.uniform(*beyond_m)) / RULER_M) * RULER_M
    if reachable(spec.arm, xy) or criterion.pointing_pose(xy) is None or not criterion.points_at(pose, xy):
        return None
    return xy


def _seen(view: TableView, xy: np.ndarray, image_px: tuple[int, int]) -> bool:
    u, v = view.object_px(xy)
    width, height = image_px
    return EDGE_PX <= u <= width - EDGE_PX and EDGE_PX <= v <= height - EDGE_PX


def _clear(spec: RobotSpec, xy: np.ndarray) -> bool:
    to_hand, to_links = clearance(spec.arm, np.array(spec.rest_pose), xy)
    return to_hand >= CLEAR_OF_HAND_M and to_links >= CLEAR_OF_LINKS_M
