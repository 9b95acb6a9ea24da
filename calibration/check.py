"""`pointing calibrate --check FILE`: does the file still describe the connected setup?

Each test re-measures one thing the file claims and reports what drifted: the devices, each
hue range still finding exactly one region, the workspace fit still predicting where the
fingertip appears, the rest pose reached and seen where it was, the limits inside what the
arm allows. Nothing moves outside the limits the arm was opened with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calibration.context import Context
from calibration.schema import Calibration
from calibration.workspace import apply
from hal.demonstrator import Placement
from hal.geometry import forward

WORKSPACE_DRIFT_PX = 5.0


@dataclass(frozen=True)
class Finding:
    item: str
    recorded: str
    now: str
    ok: bool


def check(ctx: Context, calibration: Calibration) -> list[Finding]:
    found: list[Finding] = []
    found += _devices(ctx, calibration)
    found += _hues(ctx, calibration)
    found += _limits(ctx, calibration)
    found += _workspace(ctx, calibration)
    found += _rest(ctx, calibration)
    return found


def _devices(ctx: Context, cal: Calibration) -> list[Finding]:
    now = ctx.robot.identity()
    keys = sorted(set(now) | set(cal.devices))
    return [Finding(f"device {k}", cal.devices.get(k, "-"), now.get(k, "-"), cal.devices.get(k) == now.get(k))
            for k in keys]


def _hues(ctx: Context, cal: Calibration) -> list[Finding]:
    if cal.hand is None and cal.object is None:
        return []
    ctx.move_deg(ctx.rest_pose_deg())
    ctx.robot.demonstrator.place(Placement.IN_REACH)
    image = ctx.frame().image
    out = []
    for ball in ("hand", "object"):
        section = getattr(cal, ball)
        if section is None:
            continue
        regions = ctx.find(image, ball)
        where = ", ".join(f"({r.centre[0]:.0f}, {r.centre[1]:.0f}) {r.area_px} px" for r in regions) or "none"
        out.append(Finding(f"{ball} hue {section.hue_deg[0]:g}-{section.hue_deg[1]:g} deg", "1 region",
                           f"{len(regions)}: {where}", len(regions) == 1))
    ctx.robot.demonstrator.place(Placement.NONE)
    return out


def _limits(ctx: Context, cal: Calibration) -> list[Finding]:
    if cal.limits is None:
        return []
    return [Finding(f"limits {name}", f"[{lo:g}, {hi:g}] deg", f"arm allows [{hlo:g}, {hhi:g}] deg", inside)
            for name, (lo, hi), (hlo, hhi), inside in cal.limits.against(ctx.hardware_limits_deg())]


def _workspace(ctx: Context, cal: Calibration) -> list[Finding]:
    if cal.workspace is None:
        return []
    h = np.asarray(cal.workspace.plane_to_image)
    lims = ctx.limits_deg()
    errors = []
    for f1, f2 in ((0.25, 0.5), (0.75, 0.5), (0.5, 0.25), (0.5, 0.75)):
        pose = (lims[0][0] + f1 * (lims[0][1] - lims[0][0]), lims[1][0] + f2 * (lims[1][1] - lims[1][0]))
        reached, region = ctx.hand_at(pose)
        if region is None:
            errors.append(math.inf)
            continue
        predicted = apply(h, forward(ctx.robot.arm.spec, np.radians(reached))[None])[0]
        errors.append(float(np.hypot(*(predicted - np.asarray(region.centre)))))
    worst = max(errors)
    return [Finding("workspace fit", f"residual {cal.workspace.residual_px:.2f} px",
                    f"worst of 4 poses {worst:.2f} px",
                    worst <= max(WORKSPACE_DRIFT_PX, 3 * cal.workspace.residual_px))]


def _rest(ctx: Context, cal: Calibration) -> list[Finding]:
    if cal.rest is None:
        return []
    tolerance = math.degrees(ctx.robot.arm.safety.arrival_tolerance)
    reached, region = ctx.hand_at(cal.rest.pose_deg)
    joint_error = float(np.max(np.abs(reached - np.asarray(cal.rest.pose_deg))))
    out = [Finding("rest pose reached", f"{list(cal.rest.pose_deg)} deg", f"off by {joint_error:.2f} deg",
                   joint_error <= tolerance)]
    if region is None:
        out.append(Finding("rest area", f"hand at {list(cal.rest.hand_px)} px", "hand not found", False))
    else:
        off = float(np.hypot(*(np.asarray(region.centre) - np.asarray(cal.rest.hand_px))))
        out.append(Finding("rest area", f"hand at {list(cal.rest.hand_px)} px",
                           f"{off:.1f} px away (radius {cal.rest.radius_px:g})", off <= cal.rest.radius_px))
    return out
