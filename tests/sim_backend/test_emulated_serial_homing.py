"""serial-emu with encoders mounted off by random amounts: homing through the servos' Homing
Offset register makes the arm read the physics' angles, and the arm then moves where it is told;
and with older firmware the arm polls by sync read, saying so."""

from __future__ import annotations

import math
import random

import numpy as np

from tests.pointing.run_helpers import move_and_compare_with_the_sim, open_backend_named

TICK = 2 * math.pi / 4096


def test_homing_on_serial_emu_cancels_random_encoder_offsets():
    rng = random.Random(11)
    offsets = [rng.choice([-1, 1]) * rng.randint(30, 500) for _ in range(2)] + [0, 0, 0, 0]
    with open_backend_named("serial-emu", {"sim": {"dynamixel": {"encoder_offset_ticks": offsets}}}) as robot:
        world, arm = robot.world, robot.arm
        arm.configure()
        truth, _ = world.arm.read()  # the person holds the arm where the physics has it
        assert np.all(np.abs(arm.read().positions - truth) > math.radians(2.0))
        homing = arm.homing()
        assert homing is not None
        records = homing.home(dict(zip(arm.joint_names, truth)))
        assert [r.offset for r in records] == [-o for o in offsets[:2]]
        assert np.all(np.abs(arm.read().positions - truth) <= TICK)
        arm.activate()
        goal = np.radians([60.0, 150.0])
        result = arm.move_to(goal)
        moved, _ = world.arm.read()
        assert np.all(np.abs(moved - goal) <= arm.safety.arrival_tolerance)
        assert np.allclose(result.state.positions, moved, atol=math.radians(0.1))


def test_older_firmware_is_polled_by_sync_read_and_the_arm_says_so():
    with open_backend_named("serial-emu", {"sim": {"dynamixel": {"fast_sync_read": False}}}) as robot:
        move_and_compare_with_the_sim(robot, [50.0, 140.0], atol_deg=0.1)
        assert robot.arm.negotiated()["read"].startswith("sync read (fast sync read refused: servo id 1 ")
    with open_backend_named("serial-emu") as robot:
        move_and_compare_with_the_sim(robot, [50.0, 140.0], atol_deg=0.1)
        assert robot.arm.negotiated() == {"read": "fast sync read (0x8A)"}
