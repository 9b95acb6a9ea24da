"""Where the arm can reach and where out-of-reach pointing targets lie, in table metres.

The camera view and the scripted demonstrator both draw on these, so the targets the
demonstrator picks are by construction the ones the camera was framed to show.
"""

from __future__ import annotations

import numpy as np

from hal.geometry import PointingCriterion, forward
from hal.spec import ArmSpec


def joint_grid(arm: ArmSpec, n: int = 91, shrink: float = 0.0) -> np.ndarray:
    """An n x n grid of (J1, J2) over the limits, each shrunk by `shrink` rad at both ends."""
    axes = [np.linspace(lim.lower + shrink, lim.upper - shrink, n) for lim in arm.limits]
    j1, j2 = np.meshgrid(*axes, indexing="ij")
    return np.stack([j1.ravel(), j2.ravel()], axis=-1)


def reachable_points(arm: ArmSpec, n: int = 91) -> np.ndarray:
    """Fingertip positions over a joint grid; its extremes are the reachable set's extent."""
    return forward(arm, joint_grid(arm, n))


def straight_pose(arm: ArmSpec, j1: float) -> np.ndarray:
    """The straightest pose the limits allow, the one pointing poses use (Pose 2)."""
    return np.array([j1, arm.limits[1].upper])


def beyond_hand(criterion: PointingCriterion, pose: np.ndarray, distance: float) -> np.ndarray:
    """The table point `distance` metres past the hand of `pose` on the line from the eye."""
    hand = forward(criterion.spec, pose)
    direction = hand - criterion.eye
    return hand + distance * direction / np.linalg.norm(direction)


def out_of_reach_points(
    criterion: PointingCriterion, band: tuple[float, float], n: int = 91
) -> np.ndarray:
    """The out-of-reach targets at both ends of `band`, for straight poses across J1's limits."""
    lim = criterion.spec.limits[0]
    return np.array([
        beyond_hand(criterion, straight_pose(criterion.spec, j1), d)
        for j1 in np.linspace(lim.lower, lim.upper, n)
        for d in band
    ])
