"""Joint limits: drive each joint toward each end and record where it really stops.

Three ways to find an end: a sweep in small steps (the arm stops itself at a hard stop: a
step that does not arrive is a stall), jogging with keys, or moving the joint by hand with
the torque off. Whatever the way, nothing is commanded past the limits the arm was opened
with (the safety layer clips there), and a recorded limit outside them is refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from calibration.context import Context
from calibration.schema import JointLimitsCal
from hal.errors import HalError, MoveTimeoutError

SWEEP_STEP_DEG = 2.0
STEP_TIMEOUT_S = 3.0
STALL_MARGIN_DEG = 2.0  # back off from a hard stop, so the run never leans on it
JOG_KEYS = {"a": -1.0, "d": 1.0, "A": -5.0, "D": 5.0}


def run(ctx: Context) -> dict[str, JointLimitsCal]:
    ctx.answers.say("[bold]Joint limits[/bold]: each joint toward each end, the other joint at rest.")
    hardware = ctx.hardware_limits_deg()
    proposed = ctx.limits_deg()
    found: list[list[float]] = []
    known = [list(h) for h in hardware]  # narrowed as ends are found, so every start is inside
    for j, name in enumerate(ctx.robot.arm.joint_names):
        ends = []
        for side, end in (("lower", 0), ("upper", 1)):
            ctx.move_deg(_inside(ctx.rest_pose_deg(), known))
            how = "sweep" if ctx.answers.automatic else ctx.answers.choose(
                f"{name} {side} end: sweep, jog with keys, by hand (torque off), or keep {proposed[j][end]:g} deg",
                ["sweep", "jog", "hand", "keep"], default="sweep")
            if how == "keep":
                ends.append(proposed[j][end])
                continue
            value = {"sweep": _sweep, "jog": _jog, "hand": _by_hand}[how](ctx, j, hardware[j][end])
            ends.append(round(value, 2))
            known[j][end] = value
            ctx.answers.say(f"  {name} {side} end: {value:.2f} deg")
        found.append(ends)
    limits = JointLimitsCal(j1_deg=tuple(found[0]), j2_deg=tuple(found[1]))
    refuse_outside(limits, hardware, ctx.robot.arm.device_name)
    ctx.move_deg(_inside(ctx.rest_pose_deg(), (limits.j1_deg, limits.j2_deg)))
    return {"limits": limits}


def refuse_outside(limits: JointLimitsCal, hardware: tuple[tuple[float, float], ...], device: str) -> None:
    for name, (lo, hi), (hlo, hhi), inside in limits.against(hardware):
        if not inside:
            raise ValueError(f"limits.{name}_deg: [{lo:g}, {hi:g}] lies outside what {device} allows "
                             f"[{hlo:g}, {hhi:g}] deg")


def _clip(value: float, limit: Sequence[float]) -> float:
    lo, hi = limit
    return float(np.clip(value, lo, hi))


def _inside(pose: tuple[float, float], limits: Sequence[Sequence[float]]) -> tuple[float, float]:
    return (_clip(pose[0], limits[0]), _clip(pose[1], limits[1]))


def _sweep(ctx: Context, joint: int, end_deg: float) -> float:
    pose = np.degrees(ctx.robot.arm.read().positions)
    direction = math.copysign(1.0, end_deg - pose[joint])
    while abs(end_deg - pose[joint]) > 1e-9:
        goal = pose.copy()
        goal[joint] = pose[joint] + direction * min(SWEEP_STEP_DEG, abs(end_deg - pose[joint]))
        try:
            ctx.robot.arm.move_to(np.radians(goal), timeout=STEP_TIMEOUT_S)
        except MoveTimeoutError:
            # The safety layer stopped the arm at the stall; start it again and back off.
            ctx.robot.arm.reset_estop()
            ctx.ensure_active()
            stopped = np.degrees(ctx.robot.arm.read().positions)[joint]
            ctx.answers.say(f"  stalled at {stopped:.2f} deg (hard stop); backing off {STALL_MARGIN_DEG:g} deg")
            back = np.degrees(ctx.robot.arm.read().positions)
            back[joint] = stopped - direction * STALL_MARGIN_DEG
            ctx.move_deg(tuple(back))
            return float(back[joint])
        pose = goal
    # Arrived within tolerance at the limit the arm allows: that limit is the end.
    return end_deg


def _jog(ctx: Context, joint: int, end_deg: float) -> float:
    pose = np.degrees(ctx.robot.arm.read().positions)
    name = ctx.robot.arm.joint_names[joint]
    keys = ", ".join(f"{k} {v:+g}" for k, v in JOG_KEYS.items())
    while True:
        line = ctx.answers.text(f"{name} at {pose[joint]:.2f} deg; keys ({keys}), several at once; "
                                "Enter records here", "")
        if not line:
            return float(pose[joint])
        for key in line.strip():
            if key not in JOG_KEYS:
                ctx.answers.say(f"[red]'{key}' is not a jog key ({keys})[/red]")
                break
            goal = pose.copy()
            goal[joint] += JOG_KEYS[key]
            result = ctx.robot.arm.move_to(np.radians(goal))
            pose = np.degrees(result.state.positions)
            if result.target.clipped:
                ctx.answers.say(f"  held at the arm's limit: {'; '.join(result.target.reasons)}")
                break


def _by_hand(ctx: Context, joint: int, end_deg: float) -> float:
    arm = ctx.robot.arm
    name = arm.joint_names[joint]
    arm.deactivate()
    arm.disable()
    try:
        ctx.answers.wait(f"Torque is off: move {name} by hand to its end, and hold it there")
        value = float(np.degrees(arm.read().positions)[joint])
        ctx.answers.wait("Recorded. Put the arm back near the rest pose and let go")
    finally:
        try:
            ctx.ensure_active()
        except HalError as exc:
            ctx.answers.say(f"[red]the arm cannot start again: {exc}[/red]")
            raise
    lo, hi = ctx.hardware_limits_deg()[joint]
    if not lo <= value <= hi:
        raise ValueError(f"limits.{name}_deg: {value:.2f} deg lies outside what {arm.device_name} "
                         f"allows [{lo:g}, {hi:g}] deg")
    return value
