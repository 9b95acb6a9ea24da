"""The eye point E: the robot's head projected on the table, from which pointing is judged.

Given in metres (its offset from the shoulder along the backplane), or as the pixel where a
marker under the head appears; a pixel is carried into the arm's plane by the workspace fit.
"""

from __future__ import annotations

import math

import numpy as np

from calibration.context import Context
from calibration.schema import EyeCal, WorkspaceCal
from calibration.workspace import apply

OFF_BACKPLANE_M = 0.03  # further than this from the backplane is a marker put in the wrong place


def _offset(text: str, workspace: WorkspaceCal | None) -> tuple[float, tuple[float, float] | None]:
    parts = text.replace(",", " ").split()
    if len(parts) == 1:
        offset = float(parts[0])
        if not (math.isfinite(offset) and 0.0 < offset <= 5.0):
            raise ValueError(f"eye offset: {offset:g} m; allowed (0, 5] m")
        return offset, None
    if len(parts) != 2:
        raise ValueError(f"eye point: give an offset in m ('0.34') or a pixel ('u v'), got {text!r}")
    if workspace is None:
        raise ValueError("eye point: a pixel needs the workspace step's camera fit; run it first or give metres")
    pixel = (float(parts[0]), float(parts[1]))
    x, y = apply(np.linalg.inv(np.asarray(workspace.plane_to_image)), np.array([pixel]))[0]
    if abs(y) > OFF_BACKPLANE_M or x >= 0:
        raise ValueError(f"eye point: pixel {pixel} lies at ({x:.3f}, {y:.3f}) m; the eye must be on the "
                         f"backplane (|y| <= {OFF_BACKPLANE_M} m) on the far side of the shoulder (x < 0)")
    return round(-float(x), 4), pixel


def run(ctx: Context) -> dict[str, EyeCal]:
    ctx.answers.say("[bold]Eye point[/bold]: the robot's head on the backplane, seen from above.")
    workspace = ctx.section("workspace")
    offset, pixel = ctx.answers.parsed("Eye point: offset from the shoulder in m, or its pixel 'u v'",
                                       f"{ctx.defaults.eye_offset_m:g}", lambda text: _offset(text, workspace))
    return {"eye": EyeCal(offset_m=offset, pixel=pixel)}
