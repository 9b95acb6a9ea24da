"""Colour blobs measured the way the vision module will: HSV thresholds from the config."""

from __future__ import annotations

import cv2
import numpy as np

from pointing.setup.config import ColourConfig


def hsv(image: np.ndarray) -> np.ndarray:
    """H in degrees 0-360, S and V in 0-1."""
    return cv2.cvtColor(image.astype(np.float32) / 255.0, cv2.COLOR_BGR2HSV)


def mask(image: np.ndarray, colour: ColourConfig) -> np.ndarray:
    h, s, v = np.moveaxis(hsv(image), -1, 0)
    lo, hi = colour.hue_deg
    in_hue = (h >= lo) & (h <= hi) if lo < hi else (h >= lo) | (h <= hi)
    return in_hue & (s >= colour.saturation_min) & (v >= colour.value_min)


def centroid(image: np.ndarray, colour: ColourConfig) -> np.ndarray | None:
    """Centroid (u, v) in pixel index coordinates, or None when no pixel matches."""
    rows, cols = np.nonzero(mask(image, colour))
    if rows.size == 0:
        return None
    return np.array([cols.mean(), rows.mean()])
