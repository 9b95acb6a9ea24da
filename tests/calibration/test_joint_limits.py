"""The joint-limit step on an arm with hard stops: sweep, jog, by hand; never past the limits."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from calibration import joint_limits
from calibration.context import Context, Defaults
from calibration.ui import Answers
from hal.mock import MockArm
from hal.registry import Robot
from hal.safety import SafeArm
from hal.spec import ArmSpec, JointLimits, SafetySpec

LIMITS_DEG = ((30.0, 110.0), (60.0, 180.0))


class HardStopArm(MockArm):
    """A mock arm whose joints meet mechanical stops inside the limits it is opened with."""

    def __init__(self, spec: ArmSpec, stops_deg: tuple[tuple[float, float], ...]) -> None:
        super().__init__(spec, start=np.radians([105.0, 70.0]))
        self.hard_stops = np.radians(np.array(stops_deg))
        self.manual_clock.on_sleep.append(self._meet_stops)

    def _meet_stops(self, _seconds: float) -> None:
        self.position = np.clip(self.position, self.hard_stops[:, 0], self.hard_stops[:, 1])


class Scripted(Answers):
    """Replays answers in order; a callable answer is an action the person takes."""

    def __init__(self, replies: list[str | Callable[[], None]]) -> None:
        super().__init__(Console(quiet=True))
        self.replies = list(replies)

    def _next(self) -> str:
        reply = self.replies.pop(0)
        if callable(reply):
            reply()
            return ""
        return reply

    def confirm(self, question: str, default: bool = True) -> bool:
        reply = self._next()
        return default if reply == "" else reply == "y"

    def choose(self, question: str, choices, default: str) -> str:
        reply = self._next() or default
        assert reply in choices, (question, reply)
        return reply

    def number(self, question: str, default: float, low: float, high: float) -> float:
        reply = self._next()
        return default if reply == "" else float(reply)

    def text(self, question: str, default: str) -> str:
        return self._next() or default

    def wait(self, instruction: str) -> None:
        self._next()


def _context(answers: Answers, stops_deg=LIMITS_DEG) -> tuple[Context, HardStopArm]:
    spec = ArmSpec(("j1", "j2"), (0.14, 0.20), tuple(JointLimits(*np.radians(pair)) for pair in LIMITS_DEG))
    mock = HardStopArm(spec, stops_deg)
    arm = SafeArm(mock, SafetySpec(max_speed=math.radians(90.0), watchdog_timeout=1.0, control_period=0.01,
                                   move_timeout=10.0, arrival_tolerance=math.radians(0.5),
                                   hold_tolerance=math.radians(2)))
    arm.configure()
    arm.activate()
    robot = Robot(arm, camera=None, demonstrator=None, name="mock")  # type: ignore[arg-type] - this step never looks
    defaults = Defaults(hand=None, object=None, min_area_px=20, kernel_px=3, limits_deg=LIMITS_DEG,  # type: ignore[arg-type]
                        rest_pose_deg=(105.0, 70.0), rest_radius_px=25.0, eye_offset_m=0.34, cover_threshold_px=10.0)
    return Context(robot, defaults, answers, Path("unused")), mock


def _never_past_limits(mock: MockArm) -> None:
    sent = np.degrees(np.array(mock.received))
    for j, (lo, hi) in enumerate(LIMITS_DEG):
        assert sent[:, j].min() >= lo - 1e-9 and sent[:, j].max() <= hi + 1e-9


def test_sweep_stops_at_a_hard_stop_and_backs_off() -> None:
    ctx, mock = _context(Scripted(["sweep"] * 4), stops_deg=((30.0, 108.3), (64.3, 180.0)))
    limits = joint_limits.run(ctx)["limits"]
    assert limits.j1_deg[0] == 30.0 and limits.j2_deg[1] == 180.0  # no stop met: the arm's own limit
    assert limits.j1_deg[1] == pytest.approx(108.3 - joint_limits.STALL_MARGIN_DEG, abs=0.05)
    assert limits.j2_deg[0] == pytest.approx(64.3 + joint_limits.STALL_MARGIN_DEG, abs=0.05)
    _never_past_limits(mock)
    assert not ctx.robot.arm.estop_latched


def test_jog_is_held_at_the_arm_limit() -> None:
    replies = ["jog", "AAAAAAAAAAAAAAAAAAAA", "", "jog", "dd", "a", "", "keep", "keep"]
    ctx, mock = _context(Scripted(replies))
    limits = joint_limits.run(ctx)["limits"]
    assert limits.j1_deg == (30.0, 106.0)  # 20 jogs of -5 deg stop at 30; rest 105 + 1 + 1 - 1
    assert limits.j2_deg == LIMITS_DEG[1]
    _never_past_limits(mock)


def test_by_hand_reads_where_the_person_left_the_joint() -> None:
    ctx, mock = _context(Scripted([]))

    def push_to(deg: float) -> Callable[[], None]:
        def act() -> None:
            assert not mock.enabled  # torque is off while the person moves it
            mock.position[0] = math.radians(deg)
        return act

    def back() -> None:
        mock.position[0] = math.radians(104.0)

    ctx.answers.replies = ["hand", push_to(33.0), back, "keep", "keep", "keep"]  # type: ignore[attr-defined]
    limits = joint_limits.run(ctx)["limits"]
    assert limits.j1_deg == (33.0, 110.0)
    assert mock.enabled and ctx.robot.arm.state.name == "ACTIVE"


def test_a_limit_outside_what_the_arm_allows_is_refused() -> None:
    from calibration.schema import JointLimitsCal

    with pytest.raises(ValueError, match=r"limits.j1_deg: \[25, 110\] lies outside what arm allows \[30, 110\]"):
        joint_limits.refuse_outside(JointLimitsCal(j1_deg=(25.0, 110.0), j2_deg=(60.0, 180.0)), LIMITS_DEG, "arm")
