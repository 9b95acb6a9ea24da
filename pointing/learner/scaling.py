"""Affine scalings between the robot's units and the MRAN's.

Our reading (docs/ARCHITECTURE.md, "How we read the paper"; the paper does not say how it scales): the MRAN sees the
workspace box in pixels mapped to [-1, 1]^2 and produces each joint's range mapped to
[0, 1]. The paper's thresholds e1, e2, e3 are only meaningful in such units: e3 = 0.4 is a
fifth of the box's side, e1 = 0.05 is 4 deg on J1's 80 deg range.

Both maps are affine and unclipped: a point outside the box maps outside [-1, 1] and back
again exactly. Clipping, where it is wanted, is the caller's decision.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np


class BoxScaler:
    """Pixel box (x_min, y_min, x_max, y_max) <-> [-1, 1]^2, per axis (not aspect-preserving)."""

    def __init__(self, x_min: float, y_min: float, x_max: float, y_max: float) -> None:
        lo = np.array([x_min, y_min], dtype=float)
        hi = np.array([x_max, y_max], dtype=float)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError(f"box must be finite, got {(x_min, y_min, x_max, y_max)}")
        if np.any(hi <= lo):
            box = (x_min, y_min, x_max, y_max)
            raise ValueError(f"box must have x_min < x_max and y_min < y_max, got {box}")
        self.lower, self.upper = lo, hi
        self._half = (hi - lo) / 2.0
        self._mid = (hi + lo) / 2.0

    @property
    def box(self) -> tuple[float, float, float, float]:
        return (float(self.lower[0]), float(self.lower[1]), float(self.upper[0]), float(self.upper[1]))

    def transform(self, p: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) -> scaled (..., 2); the box's corners go to -1 and +1."""
        return (np.asarray(p, dtype=float) - self._mid) / self._half

    def inverse(self, u: np.ndarray) -> np.ndarray:
        """Scaled (..., 2) -> pixels (..., 2)."""
        return np.asarray(u, dtype=float) * self._half + self._mid

    @classmethod
    def around(cls, points: np.ndarray, margin: float = 0.0) -> BoxScaler:
        """The bounding box of `points` (n, 2), grown by `margin` on every side."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
        return cls(lo[0], lo[1], hi[0], hi[1])

    def __repr__(self) -> str:
        return f"BoxScaler{self.box}"


def limit_arrays(limits: Iterable[Any]) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) arrays from pairs or from objects with .lower/.upper (hal's JointLimits)."""
    lower, upper = [], []
    for lim in limits:
        if hasattr(lim, "lower") and hasattr(lim, "upper"):
            lower.append(lim.lower)
            upper.append(lim.upper)
        else:
            a, b = lim
            lower.append(a)
            upper.append(b)
    return np.array(lower, dtype=float), np.array(upper, dtype=float)


class RangeScaler:
    """Per-joint [lower, upper] (radians) <-> [0, 1]."""

    def __init__(self, limits: Sequence[Any]) -> None:
        lower, upper = limit_arrays(limits)
        if lower.size == 0:
            raise ValueError("at least one joint range is required")
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
            raise ValueError(f"joint ranges must be finite, got {list(zip(lower, upper))}")
        if np.any(upper <= lower):
            raise ValueError(f"every joint range needs lower < upper, got {list(zip(lower, upper))}")
        self.lower, self.upper = lower, upper
        self._span = upper - lower

    @property
    def limits(self) -> tuple[tuple[float, float], ...]:
        return tuple((float(a), float(b)) for a, b in zip(self.lower, self.upper))

    def transform(self, q: np.ndarray) -> np.ndarray:
        """Radians (..., n_joints) -> [0, 1] (..., n_joints) inside the ranges."""
        return (np.asarray(q, dtype=float) - self.lower) / self._span

    def inverse(self, u: np.ndarray) -> np.ndarray:
        return self.lower + np.asarray(u, dtype=float) * self._span

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Radians clipped into the ranges."""
        return np.clip(np.asarray(q, dtype=float), self.lower, self.upper)

    def __repr__(self) -> str:
        return f"RangeScaler({self.limits})"
