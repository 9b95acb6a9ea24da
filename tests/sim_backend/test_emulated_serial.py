"""The `serial-emu` backend: DynamixelArm over a pty to emulated servos that are the sim arm."""

from __future__ import annotations

import numpy as np

from tests.pointing.run_helpers import move_and_compare_with_the_sim, open_backend_named


def _robot(overrides=None):
    return open_backend_named("serial-emu", overrides)


def test_goals_on_the_wire_move_the_physics_and_present_follows():
    with _robot() as robot:
        emulator = move_and_compare_with_the_sim(robot, [50.0, 140.0], atol_deg=0.1)
        assert {r.id for r in emulator.goal_log} == {1, 2, 3, 4, 5, 6}


def test_five_percent_dropped_replies_are_retried_not_fatal():
    with _robot({"sim": {"dynamixel": {"drop_p": 0.05, "fault_seed": 3, "timeout_s": 0.02}}}) as robot:
        robot.arm.configure()
        robot.arm.activate()
        for goal_deg in ([40.0, 100.0], [100.0, 170.0], [70.0, 120.0]):
            robot.arm.move_to(np.radians(goal_deg))
        dynamixel = robot.lab_arm
        assert robot.emulator.faults.injected["dropped"] > 0
        assert dynamixel.stats.retries > 0 and dynamixel.counters.device_faults == 0
        # a sync read whose retries all lost one of six replies was recovered by single reads
        assert dynamixel.counters.sync_read_fallbacks == dynamixel.stats.failures


