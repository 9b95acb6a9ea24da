"""What every step works with: the opened robot, the proposals it starts from, the draft.

The wizard knows only the HAL: the CLI opens the robot and turns the config into the plain
`Defaults` below, so nothing here reads a config file.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from calibration.schema import Calibration, ColourCal, JointLimitsCal, RestCal
from calibration.ui import Answers
from hal.errors import HalError
from hal.lifecycle import LifecycleState
from hal.registry import Robot
from hal.types import Frame
from segmentation.colour import ColourRange, find_regions

LONG_MOVE_S = 1.0  # a motion longer than this is announced


@dataclass(frozen=True)
class Defaults:
    """The proposals a step makes when it has measured nothing better (from the config)."""

    hand: ColourRange
    object: ColourRange
    min_area_px: int
    kernel_px: int
    limits_deg: tuple[tuple[float, float], tuple[float, float]]
    rest_pose_deg: tuple[float, float]
    rest_radius_px: float
    eye_offset_m: float
    cover_threshold_px: float


@dataclass
class Context:
    robot: Robot
    defaults: Defaults
    answers: Answers
    previews: Path
    previous: Calibration | None = None
    out: str = "the calibration file"
    draft: dict[str, Any] = field(default_factory=dict)
    """Sections measured in this session, by name; they win over the previous file's."""

    def section(self, name: str) -> Any:
        """The newest value of a section: this session's, else the previous file's, else None."""
        if name in self.draft:
            return self.draft[name]
        return None if self.previous is None else getattr(self.previous, name)

    def kept(self, name: str) -> Any:
        """What the previous file (or an earlier session's kept answers) holds, before this
        session measured anything: a re-run step proposes it."""
        return None if self.previous is None else getattr(self.previous, name)

    # --- what the steps keep asking for ------------------------------------------------
    def frame(self) -> Frame:
        return self.robot.camera.read_latest()

    def colour(self, ball: str) -> ColourRange:
        cal: ColourCal | None = self.section(ball)
        if cal is None:
            return getattr(self.defaults, ball)
        return ColourRange(cal.hue_deg, cal.saturation_min, cal.value_min)

    def find(self, image: np.ndarray, ball: str) -> list:
        return find_regions(image, self.colour(ball), self.defaults.min_area_px, self.defaults.kernel_px)

    def limits_deg(self) -> tuple[tuple[float, float], tuple[float, float]]:
        cal: JointLimitsCal | None = self.section("limits")
        if cal is None:
            return self.defaults.limits_deg
        return (cal.j1_deg, cal.j2_deg)

    def hardware_limits_deg(self) -> tuple[tuple[float, float], ...]:
        """What the arm was opened with: no calibrated limit may lie outside it."""
        return tuple((math.degrees(lim.lower), math.degrees(lim.upper)) for lim in self.robot.arm.spec.limits)

    def rest_pose_deg(self) -> tuple[float, float]:
        cal: RestCal | None = self.section("rest")
        return cal.pose_deg if cal is not None else self.defaults.rest_pose_deg

    def move_deg(self, pose_deg: tuple[float, float]) -> np.ndarray:
        """Move and wait; returns where the arm really is, deg. A move that takes more than
        a second at the rate limit is announced first, so a slow line is not mistaken for a hang."""
        self.ensure_active()
        self.announce_move(pose_deg)
        result = self.robot.arm.move_to(np.radians(np.asarray(pose_deg, dtype=float)))
        return np.degrees(result.state.positions)

    def announce_move(self, pose_deg: tuple[float, float]) -> None:
        now = np.degrees(self.robot.arm.read().positions)
        seconds = float(np.max(np.abs(np.asarray(pose_deg, dtype=float) - now))) / math.degrees(
            self.robot.arm.safety.max_speed)
        if seconds > LONG_MOVE_S:
            self.answers.say(f"  moving to J1 {pose_deg[0]:.1f} deg, J2 {pose_deg[1]:.1f} deg "
                             f"(about {seconds:.0f} s at the rate limit)")

    def ensure_active(self) -> None:
        """Activate the arm if a step left it inactive (torque off, a stall's stop) or a
        failed activation left it in error (made safe; it is reset and brought up again)."""
        arm = self.robot.arm
        if arm.state is LifecycleState.ERROR:
            arm.reset()
        if arm.state is LifecycleState.UNCONFIGURED:
            arm.configure()
        if arm.state is not LifecycleState.ACTIVE:
            arm.activate()  # which switches the power stage on, from where the arm stands

    @contextmanager
    def torque_off(self) -> Iterator[None]:
        """Torque (the power stage) off while a person moves or holds the arm by hand, then on
        again where they left it; an arm that cannot start again is said before it is raised."""
        arm = self.robot.arm
        if arm.state is LifecycleState.ACTIVE:
            arm.deactivate()
        arm.disable()
        try:
            yield
        finally:
            try:
                self.ensure_active()
            except HalError as exc:
                self.answers.say(f"[red]the arm cannot start again: {exc}[/red]")
                raise

    def hand_at(self, pose_deg: tuple[float, float]) -> tuple[np.ndarray, Any]:
        """Move to a pose, look, and return (measured joints deg, the one hand region or None)."""
        reached = self.move_deg(pose_deg)
        regions = self.find(self.frame().image, "hand")
        return reached, (regions[0] if len(regions) == 1 else None)
