"""Synthetic scenes for the hue calibration: a table, coloured discs, casts, noise, blur."""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import cv2
import numpy as np

from segmentation.colour import ColourRange, select

W, H = 320, 240
MIN_AREA_PX, KERNEL_PX = 20, 3
TABLE_RGB = (205, 195, 180)  # a light, faintly warm table top: hue about 36 deg, saturation 0.12

# (hue deg, saturation, value) of the balls drawn; red straddles 0/360 deg once noise is added.
ORANGE = (28.0, 1.0, 1.0)
PINK = (330.0, 0.6, 1.0)
RED = (358.0, 0.9, 0.9)


@dataclass(frozen=True)
class Look:
    """How the camera renders the scene: white balance gains (B, G, R), brightness, noise, blur."""

    gains: tuple[float, float, float] = (1.0, 1.0, 1.0)
    brightness: float = 1.0
    noise: float = 0.0
    blur_sigma: float = 0.0


@dataclass(frozen=True)
class Disc:
    centre: tuple[int, int]
    radius: int
    hsv: tuple[float, float, float]

    def mask(self) -> np.ndarray:
        m = np.zeros((H, W), np.uint8)
        cv2.circle(m, self.centre, self.radius, 255, -1)
        return m > 0


def _bgr(hsv: tuple[float, float, float]) -> np.ndarray:
    r, g, b = colorsys.hsv_to_rgb(hsv[0] / 360.0, hsv[1], hsv[2])
    return np.array([b, g, r]) * 255.0


def scene(discs: list[Disc], look: Look = Look(), seed: int = 0) -> np.ndarray:
    """A BGR frame: a shaded table with a dark strip along its edge, and the discs, each
    darker toward its rim like a lit ball, seen through `look`."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:H, 0:W].astype(float)
    light = 0.92 + 0.08 * np.cos((cols / W - 0.3) * np.pi) * np.cos((rows / H - 0.4) * np.pi)
    image = np.array(TABLE_RGB[::-1], float) * light[..., None]
    image[H - 20 :] = (80.0, 80.0, 85.0)
    for d in discs:
        r2 = ((cols - d.centre[0]) ** 2 + (rows - d.centre[1]) ** 2) / d.radius**2
        shade = np.clip(1.0 - 0.35 * r2, 0.0, 1.0)[..., None]
        image = np.where(d.mask()[..., None], _bgr(d.hsv) * shade, image)
    image = image * np.array(look.gains) * look.brightness
    if look.blur_sigma > 0:
        image = cv2.GaussianBlur(image, (0, 0), look.blur_sigma)
    image = image + rng.normal(0.0, look.noise, image.shape)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a > 0, b > 0
    return float(np.count_nonzero(a & b)) / float(np.count_nonzero(a | b))


def range_iou(image: np.ndarray, colour: ColourRange, truth: np.ndarray) -> float:
    """IoU of what `colour` selects in the frame (the run's own segmentation) with `truth`."""
    return iou(select(image, colour, KERNEL_PX), truth)
