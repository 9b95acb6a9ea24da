"""Where the arm can reach and where out-of-reach pointing targets lie, in table metres.

The camera view and the scripted demonstrator both draw on these, so the targets the
demonstrator picks are by construction the ones the camera was framed to show.
"""

from __future__ import annotations

import numpy as np

from hal.geometry import PointingCriterion, beyond_hand, forward, straight_pose

__all__ = ["beyond_hand", "joint_grid", "out_of_reach_points", "reachable_points", "straight_pose"]
from hal.spec import ArmSpec


def joint_grid(arm: ArmSpec, n: int = 91, shrink: float = 0.0) -> np.ndarray:
    """An n x n grid of (J1, J2) over the limits, each shrunk by `shrink` rad at both ends."""
    axes = [np.linspace(lim.lower + shrink, lim.upper - shrink, n) for lim in arm.limits]
    j1, j2 = np.meshgrid(*axes, indexing="ij")
    return np.stack([j1.ravel(), j2.ravel()], axis=-1)


def reachable_points(arm: ArmSpec, n: int = 91) -> np.ndarray:
    """Fingertip positions over a joint grid; its extremes are the reachable set's extent."""
    return forward(arm, joint_grid(arm, n))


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
