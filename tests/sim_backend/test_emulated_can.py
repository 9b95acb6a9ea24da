"""The `can-emu` backend: Cia402Arm over a virtual CAN bus to emulated drives that are the sim arm."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_iface.cia402 import State
from hal.errors import DeviceFault
from tests.pointing.run_helpers import assert_short_run_finishes, move_and_compare_with_the_sim, open_backend_named


def _robot(overrides=None):
    return open_backend_named("can-emu", overrides)


def _trajectory():
    with _robot() as robot:
        robot.arm.configure()
        robot.arm.activate()
        states = [robot.arm.move_to(np.radians(goal)).state.positions
                  for goal in ([50.0, 140.0], [90.0, 100.0])]
        return np.array(states), robot.extras["world"].time


def test_set_points_on_the_bus_move_the_physics_and_position_actual_follows():
    with _robot() as robot:
        emulator = move_and_compare_with_the_sim(robot, [50.0, 140.0], atol_deg=0.01)
        assert emulator[1].received_targets and emulator[2].received_targets
        assert all(emulator[n].state == State.OPERATION_ENABLED for n in range(1, 7))


def test_runs_repeat_step_for_step():
    first, second = _trajectory(), _trajectory()
    assert first[1] == second[1]
    assert np.array_equal(first[0], second[0])


def test_a_stuck_joint_becomes_a_device_fault_and_the_arm_stops():
    with _robot() as robot:
        emulator = robot.extras["emulator"]
        robot.arm.configure()
        robot.arm.activate()
        emulator[2].faults.stuck = True
        with pytest.raises(DeviceFault) as caught:
            robot.arm.move_to(np.radians([70.0, 150.0]))
        assert "node 2" in caught.value.message and "virtual channel pointing-can-emu" in caught.value.message
        assert "0x8611" in caught.value.message
        assert emulator[2].state == State.FAULT
        assert all(emulator[n].state == State.QUICK_STOP_ACTIVE for n in (1, 3, 4, 5, 6))


def test_a_short_can_emu_run_finishes(tmp_path):
    assert_short_run_finishes("can-emu", tmp_path)


def test_a_set_point_queued_behind_an_unacknowledged_one_is_what_the_drives_move_to():
    with _robot() as robot:
        emulator, arm = robot.extras["emulator"], robot.extras["cia402"]
        robot.arm.configure()
        robot.arm.activate()
        robot.arm.clock.sleep(0.01)
        here = robot.arm.read().positions  # the activation's handshake ends here...
        robot.arm.clock.sleep(0.01)  # ...and the drives' answer to that is in after a step
        assert arm.client.setpoint_handshakes == {}
        first, latest = here + np.radians([0.2, 0.0]), here + np.radians([0.4, 0.0])
        with emulator.lock:  # the drives hear nothing until both set-points are written
            arm.command(first)
            arm.command(latest)
        assert arm.client.setpoint_handshakes["j1"].queued is not None  # the write did not wait
        robot.arm.clock.sleep(0.01)  # one step: the bridge sends the queued one before moving
        assert emulator[1].target == arm.joints[0].scaling.to_counts(latest[0])
        assert "j1" not in arm.client.setpoint_handshakes or \
            arm.client.setpoint_handshakes["j1"].queued is None
