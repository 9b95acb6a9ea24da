"""From pixels to table metres without the simulator's truth: the camera evaluation's ruler.

The calibration wizard's workspace step fits a homography from the arm's plane (where the
fingertip moves, `arm.plane_height_m` above the table) to the image. The object rests lower,
its centre at `evaluation.object_height_m`, so the camera sees it displaced toward the point
under the lens, by parallax: a ray from the lens at height H through the object's centre at
height h_o crosses the arm's plane (height h_f) at N + k (P - N), k = (H - h_f) / (H - h_o),
where N is the table point under the lens and P the object. With H and N measured (a tape
and a plumb line), the object's own homography is the arm plane's composed with that scaling.
A backend that knows its camera (the simulator) gives both planes from its camera model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import cv2
import numpy as np

GRID = 9  # points per side of the grid a camera model is sampled on


class CameraModel(Protocol):
    def project(self, xy: np.ndarray, height: float = 0.0) -> np.ndarray:
        """Pixel (u, v) of the table point `xy` (m) raised by `height` metres."""
        ...


@dataclass(frozen=True)
class TableView:
    """Table metres <-> pixels for the object's centre; `parallax` says how its height was
    taken into account: "camera model", "corrected" (lens height and position given) or
    "uncorrected" (read in the arm's plane: off by a few per cent of the distance from the
    point under the lens)."""

    object_plane: np.ndarray  # 3 x 3, table metres of the object -> pixels
    parallax: Literal["camera model", "corrected", "uncorrected"]

    def object_xy(self, px: np.ndarray) -> np.ndarray:
        """Where on the table (m) an object seen at pixel `px` lies."""
        return _through(np.linalg.inv(self.object_plane), px)

    def object_px(self, xy: np.ndarray) -> np.ndarray:
        """Where an object at table point `xy` (m) appears."""
        return _through(self.object_plane, xy)

    @classmethod
    def from_fit(cls, arm_plane: np.ndarray, *, plane_height: float, object_height: float,
                 lens_height: float | None, under_lens: tuple[float, float] | None) -> TableView:
        """From the workspace fit of the arm's plane (3 x 3, table metres -> pixels); with the
        lens's height above the table and the table point under it (m), corrected for parallax.
        Raises ValueError when the lens is not above both planes."""
        h = np.asarray(arm_plane, dtype=float)
        if lens_height is None or under_lens is None:
            return cls(h, "uncorrected")
        if lens_height <= max(plane_height, object_height):
            raise ValueError(f"the lens ({lens_height:g} m) must be above the arm's plane ({plane_height:g} m) "
                             f"and the object ({object_height:g} m)")
        k = (lens_height - plane_height) / (lens_height - object_height)
        nx, ny = under_lens
        scaling = np.array([[k, 0.0, (1 - k) * nx], [0.0, k, (1 - k) * ny], [0.0, 0.0, 1.0]])
        return cls(h @ scaling, "corrected")

    @classmethod
    def from_camera(cls, camera: CameraModel, extent: tuple[np.ndarray, np.ndarray], object_height: float) -> TableView:
        """From a camera model, sampled over the table box `extent` (low, high corners, m)."""
        return cls(plane_homography(camera, extent, object_height), "camera model")


def plane_homography(camera: CameraModel, extent: tuple[np.ndarray, np.ndarray], height: float) -> np.ndarray:
    """The homography table metres -> pixels of the plane `height` above the table, as `camera`
    projects it over the box `extent`."""
    low, high = (np.asarray(v, dtype=float) for v in extent)
    axes = [np.linspace(low[i], high[i], GRID) for i in range(2)]
    xy = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=-1)
    px = np.array([camera.project(p, height) for p in xy], dtype=float)
    h, _ = cv2.findHomography(xy, px, 0)
    if h is None:
        raise ValueError("the camera model admits no homography of the table (is it looking at it?)")
    return np.asarray(h, dtype=float)


def _through(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=float).reshape(-1, 1, 2)
    return cv2.perspectiveTransform(p, np.asarray(h, dtype=float)).reshape(np.shape(points))
