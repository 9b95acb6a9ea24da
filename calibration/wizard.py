"""The wizard: the steps in order, each skippable and each re-runnable alone.

A step measures, proposes, asks, and returns the sections it calibrated; it raises ValueError
when what it found cannot be used, and the person may retry it, skip it or stop. Nothing is
written here: the caller writes the finished calibration once, so stopping (or Ctrl-C) at any
point leaves the previous file as it was.

The order follows the issue's, but for the joint limits, which come before the workspace box:
the box is the image of the reachable set, which the limits bound.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from calibration import camera_check, cover, eye_point, hue_step, joint_limits, rest_area, workspace
from calibration.calfile import now_utc
from calibration.context import Context
from calibration.schema import Calibration


@dataclass(frozen=True)
class Step:
    name: str
    title: str
    run: Callable[[Context], dict[str, Any]]
    sections: tuple[str, ...]
    """The sections of the file the step writes."""


STEPS: tuple[Step, ...] = (
    Step("camera", "camera check: a frame saved, exposure and white balance read back", camera_check.run, ("camera",)),
    Step("hue", "hue ranges of the fingertip and of the object", hue_step.run, ("hand", "object")),
    Step("limits", "joint limits, toward each end of each joint", joint_limits.run, ("limits",)),
    Step("workspace", "the reachable workspace in pixels, from a sweep of the arm", workspace.run, ("workspace",)),
    Step("rest", "the rest pose and its image region", rest_area.run, ("rest",)),
    Step("eye", "the eye point", eye_point.run, ("eye",)),
    Step("scale", "the pixel scale, from the arm's link lengths", workspace.run_scale, ("scale",)),
    Step("cover", "the cover threshold", cover.run, ("cover",)),
)
STEP_NAMES = tuple(step.name for step in STEPS)


class Stopped(Exception):
    """The person chose to stop; nothing is written."""


class StepFailed(ValueError):
    """A step could not calibrate and nobody was there to retry it (--auto)."""


def parse_steps(text: str | None) -> tuple[str, ...]:
    if not text:
        return STEP_NAMES
    names = tuple(part.strip() for part in text.split(",") if part.strip())
    unknown = [n for n in names if n not in STEP_NAMES]
    if unknown or not names:
        raise ValueError(f"unknown step {', '.join(unknown) or '(none)'}; steps: {', '.join(STEP_NAMES)}")
    return names


def calibrate(ctx: Context, steps: Sequence[str] = STEP_NAMES) -> Calibration:
    """Run the chosen steps; sections of steps not run are kept from the previous file."""
    answers = ctx.answers
    chosen = [step for step in STEPS if step.name in steps]
    for number, step in enumerate(chosen, 1):
        answers.say(f"\n[bold cyan]Step {number} of {len(chosen)}: {step.title}[/bold cyan]")
        asked = len(chosen) > 1 and not answers.automatic
        if asked and answers.choose("Run it, or skip it (keeps what the previous file has)?",
                                    ["run", "skip"], "run") == "skip":
            continue
        _run_step(ctx, step)
    return merged(ctx)


def _run_step(ctx: Context, step: Step) -> None:
    while True:
        try:
            ctx.draft.update(step.run(ctx))
            return
        except ValueError as exc:
            ctx.answers.say(f"[red]{step.name}: {exc}[/red]")
            if ctx.answers.automatic:
                raise StepFailed(f"step {step.name}: {exc}") from None
            choice = ctx.answers.choose("Retry the step, skip it, or stop without writing?",
                                        ["retry", "skip", "stop"], "retry")
            if choice == "skip":
                return
            if choice == "stop":
                raise Stopped(step.name) from None


def merged(ctx: Context) -> Calibration:
    sections: dict[str, Any] = {}
    if ctx.previous is not None:
        sections = {name: getattr(ctx.previous, name) for name in _all_sections()
                    if getattr(ctx.previous, name) is not None}
    sections.update(ctx.draft)
    if not sections:
        raise Stopped("every step was skipped; there is nothing to write")
    return Calibration(created=now_utc(), devices=ctx.robot.identity(), **sections)


def _all_sections() -> tuple[str, ...]:
    return tuple(name for step in STEPS for name in step.sections)
