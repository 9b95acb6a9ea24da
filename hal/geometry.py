"""Kinematics of the planar two-joint arm in table coordinates, and the pointing criterion.

Table frame: metres, origin under the shoulder axis, x along the backplane, y into the
workspace. J1 is the shoulder angle from +x (J1 = 90 deg points along +y); J2 is the
interior elbow angle (180 deg is straight), the forearm folding counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hal.spec import ArmSpec


def forward(spec: ArmSpec, joints: np.ndarray) -> np.ndarray:
    """Fingertip (x, y) in metres for joints (J1, J2) in radians; works on (..., 2) arrays."""
    q = np.asarray(joints, dtype=float)
    l1, l2 = spec.link_lengths
    j1, j2 = q[..., 0], q[..., 1]
    forearm = j1 + math.pi - j2
    return np.stack(
        [l1 * np.cos(j1) + l2 * np.cos(forearm), l1 * np.sin(j1) + l2 * np.sin(forearm)], axis=-1
    )


def elbow(spec: ArmSpec, joints: np.ndarray) -> np.ndarray:
    q = np.asarray(joints, dtype=float)
    l1 = spec.link_lengths[0]
    return np.stack([l1 * np.cos(q[..., 0]), l1 * np.sin(q[..., 0])], axis=-1)


def inverse(spec: ArmSpec, point: np.ndarray) -> np.ndarray | None:
    """Joints (J1, J2) that put the fingertip at `point`, within limits, or None."""
    x, y = float(point[0]), float(point[1])
    l1, l2 = spec.link_lengths
    r2 = x * x + y * y
    cos_interior = (l1 * l1 + l2 * l2 - r2) / (2 * l1 * l2)
    if not -1.0 <= cos_interior <= 1.0:
        return None
    j2 = math.acos(cos_interior)
    # The forearm folds counter-clockwise, so the shoulder sits clockwise of the target line.
    j1 = math.atan2(y, x) - math.atan2(l2 * math.sin(math.pi - j2), l1 + l2 * math.cos(math.pi - j2))
    j1 = (j1 + math.pi) % (2 * math.pi) - math.pi
    q = np.array([j1, j2])
    if all(lim.contains(v, 1e-9) for lim, v in zip(spec.limits, q)):
        return q
    return None


def reachable(spec: ArmSpec, point: np.ndarray) -> bool:
    return inverse(spec, point) is not None


def area_uniform_joints(spec: ArmSpec, rng: np.random.Generator, margin: float) -> np.ndarray | None:
    """One draw of joints (rad) `margin` inside the limits whose fingertips fall uniformly over
    the reachable area: joints drawn uniformly and kept in proportion to |det J| = L1 L2 sin J2
    (J2 in [0, pi]). None when the draw is rejected; call again."""
    j1, j2 = spec.limits
    low, high = j2.lower + margin, j2.upper - margin
    peak = 1.0 if low <= math.pi / 2 <= high else max(math.sin(low), math.sin(high))
    q = rng.uniform([j1.lower + margin, low], [j1.upper - margin, high])
    if rng.uniform(0.0, peak) > math.sin(q[1]):
        return None
    return q


def straight_pose(spec: ArmSpec, j1: float) -> np.ndarray:
    """The straightest pose the limits allow at shoulder angle `j1` (rad): the one pointing poses use (Pose 2)."""
    return np.array([j1, spec.limits[1].upper])


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from point `p` to the segment from `a` to `b` (same units)."""
    ab = b - a
    t = float(np.clip((p - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def clearance(spec: ArmSpec, joints: np.ndarray, point: np.ndarray) -> tuple[float, float]:
    """How far table point `point` lies from the fingertip and from the links of the arm at
    `joints` (m): seen from above, the arm hides what is closer."""
    knee, hand = elbow(spec, joints), forward(spec, joints)
    links = min(segment_distance(point, np.zeros(2), knee), segment_distance(point, knee, hand))
    return float(np.linalg.norm(point - hand)), links


@dataclass(frozen=True)
class PointingCriterion:
    """The paper's Pose 2, judged in the table plane (docs/ARCHITECTURE.md, "How we read the paper").

    E is the eye point: the robot's head projected onto the table, `eye_offset` metres from
    the shoulder along the backplane, on the side the folded forearm turns toward (-x).
    """

    spec: ArmSpec
    eye_offset: float
    angle_tolerance: float
    straight_tolerance: float

    @property
    def eye(self) -> np.ndarray:
        return np.array([-self.eye_offset, 0.0])

    def angle_error(self, joints: np.ndarray, target: np.ndarray) -> float:
        """Angle (rad) at E between E->hand and E->target."""
        hand = forward(self.spec, joints) - self.eye
        obj = np.asarray(target, dtype=float) - self.eye
        cross = hand[0] * obj[1] - hand[1] * obj[0]
        return abs(math.atan2(cross, float(hand @ obj)))

    def points_at(self, joints: np.ndarray, target: np.ndarray) -> bool:
        q = np.asarray(joints, dtype=float)
        straight = q[1] >= self.spec.limits[1].upper - self.straight_tolerance - 1e-9
        hand = forward(self.spec, q)
        between = np.linalg.norm(hand - self.eye) < np.linalg.norm(np.asarray(target) - self.eye)
        return bool(
            straight
            and self.angle_error(q, target) <= self.angle_tolerance
            and between
            and not reachable(self.spec, np.asarray(target))
        )

    def pointing_pose(self, target: np.ndarray) -> np.ndarray | None:
        """The straight-arm pose whose E->hand line passes through `target`, if within limits."""
        q2 = self.spec.limits[1].upper
        tip = forward(self.spec, np.array([0.0, q2]))
        radius, offset = float(np.linalg.norm(tip)), math.atan2(tip[1], tip[0])
        direction = np.asarray(target, dtype=float) - self.eye
        theta = math.atan2(direction[1], direction[0])
        # Solve |E + s*(cos theta, sin theta)| = radius for s > 0, the far intersection.
        b = float(self.eye @ np.array([math.cos(theta), math.sin(theta)]))
        disc = b * b - (float(self.eye @ self.eye) - radius * radius)
        if disc < 0:
            return None
        s = -b + math.sqrt(disc)
        hand = self.eye + s * np.array([math.cos(theta), math.sin(theta)])
        j1 = math.atan2(hand[1], hand[0]) - offset
        q = np.array([j1, q2])
        return q if self.spec.limits[0].contains(j1) else None


def beyond_hand(criterion: PointingCriterion, pose: np.ndarray, distance: float) -> np.ndarray:
    """The table point `distance` metres past the hand of `pose` on the line from the eye."""
    hand = forward(criterion.spec, pose)
    direction = hand - criterion.eye
    return hand + distance * direction / np.linalg.norm(direction)
