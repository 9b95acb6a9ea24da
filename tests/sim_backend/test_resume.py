"""Snapshots: a world restored in a new process continues exactly as the original does."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hal.demonstrator import Placement
from hal.registry import Robot
from sim_backend.backend import open_robot
from tests.sim_backend.conftest import build


def started() -> Robot:
    robot = open_robot(*build({"seed": 3}))
    robot.arm.configure()
    robot.camera.configure()
    return robot


def continue_run(robot: Robot) -> list[object]:
    """What the runner does after a checkpoint: activate, move, place, look."""
    robot.arm.activate()
    trace: list[object] = []
    for goal_deg in ([60.0, 150.0], [95.0, 100.0]):
        robot.demonstrator.place(Placement.OUT_OF_REACH)
        result = robot.arm.move_to(np.radians(goal_deg))
        trace += [result.state.positions.tolist(), result.state.timestamp,
                  robot.truth.object_xy().tolist(), robot.truth.fingertip_xy().tolist()]
    return trace


def test_restored_world_continues_exactly_like_the_original() -> None:
    with started() as original, started() as resumed:
        original.arm.activate()
        original.demonstrator.place(Placement.IN_REACH)
        original.arm.move_to(np.radians([50.0, 120.0]))
        original.arm.deactivate()  # the runner checkpoints with the arm at rest, inactive
        snapshot = json.loads(json.dumps(original.resumable.snapshot()))
        original.resumable.restore(snapshot)
        resumed.resumable.restore(snapshot)
        assert resumed.truth.time == original.truth.time
        assert continue_run(resumed) == continue_run(original)


def test_foreign_snapshot_is_refused() -> None:
    with started() as robot, pytest.raises(ValueError, match="not a sim snapshot"):
        robot.resumable.restore({"format": "something else"})
