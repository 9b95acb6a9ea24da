"""Safety paths that need a failure knob: the mock arm provides them."""

import math
import threading

import numpy as np
import pytest

from hal.camera import Camera
from hal.clock import ManualClock
from hal.errors import (
    DeviceFault,
    EStopLatchedError,
    HeldJointError,
    LifecycleError,
    MoveTimeoutError,
    StaleFrameError,
    UnsafeCommandError,
)
from hal.lifecycle import LifecycleState
from hal.mock import MockArm
from hal.safety import SafeArm
from hal.spec import CameraSpec
from hal.types import Frame
from tests.hal.conftest import SAFETY, SPEC, make_safe_arm
from tests.timing import BACKSTOP_S


def test_a_drifting_held_joint_stops_and_latches(safe_arm):
    arm, mock = safe_arm
    mock.drift_held("j4", math.radians(5))
    with pytest.raises(HeldJointError, match="held joint j4 at 5.00 deg"):
        arm.move_to(np.radians([80.0, 150.0]))
    assert arm.estop_latched and mock.stops >= 1
    with pytest.raises(EStopLatchedError):
        arm.command(np.radians([80.0, 150.0]))


def test_a_stuck_joint_times_out_and_stops(safe_arm):
    arm, mock = safe_arm
    mock.stuck.add(1)
    with pytest.raises(MoveTimeoutError, match="did not arrive within 1.00 s"):
        arm.move_to(np.radians([70.0, 170.0]), timeout=1.0)
    assert mock.stops >= 1


def test_a_device_fault_propagates_with_the_device_name(safe_arm):
    arm, mock = safe_arm
    mock.fault = "following error on j2"
    with pytest.raises(DeviceFault, match="mock-arm: following error on j2"):
        arm.move_to(np.radians([80.0, 150.0]))


def test_activation_refused_outside_the_calibrated_limits():
    arm, _ = make_safe_arm(start_deg=(20.0, 120.0))
    arm.configure()
    with pytest.raises(UnsafeCommandError, match="j1 measured at 20.00 deg, outside the calibrated limits"):
        arm.activate()
    assert arm.state is LifecycleState.INACTIVE


def test_the_watchdog_thread_stops_a_stalled_loop_on_its_own():
    clock = ManualClock()
    mock = MockArm(SPEC, clock, start=np.radians([70.0, 120.0]))
    arm = SafeArm(mock, SAFETY, watchdog_thread=True)
    arm.configure()
    arm.activate()
    clock.sleep(SAFETY.control_period)
    arm.command(np.radians([110.0, 180.0]))
    stops = mock.stops
    tripped = threading.Event()
    deactivate = mock.deactivate

    def told_to_deactivate() -> None:  # the watchdog's last act: the event this test waits for
        deactivate()
        tripped.set()

    mock.deactivate = told_to_deactivate
    clock.advance(SAFETY.watchdog_timeout * 2)  # the loop stalls; nobody calls into the arm
    assert tripped.wait(BACKSTOP_S), "the watchdog thread never tripped"
    assert arm.trips == 1 and mock.stops > stops
    assert arm.state is LifecycleState.INACTIVE
    arm.close()


class _LaggingCamera(Camera):
    """A camera whose reader thread fell behind: its newest frame is old."""

    def _grab(self):
        return np.zeros((self.spec.height, self.spec.width, 3), np.uint8), self.clock.now()

    def _latest(self):
        return Frame(np.zeros((4, 4, 3), np.uint8), self.clock.now() - 2.0, 7)


def test_read_latest_refuses_a_frame_older_than_allowed():
    camera = _LaggingCamera(CameraSpec(64, 48, max_frame_age=0.5), ManualClock(10.0), name="usb:test")
    camera.configure()
    with pytest.raises(StaleFrameError, match=r"usb:test: newest frame #7 is 2.000 s old \(allowed 0.500 s\)"):
        camera.read_latest()
    assert camera.read_latest(max_age=3.0).sequence == 7


def test_below_the_safety_layer_nothing_clips_a_target_outside_the_limits_is_refused(safe_arm):
    _, mock = safe_arm
    before = len(mock.received)
    for target in ([math.radians(110.01), math.radians(120.0)], [math.radians(70.0), math.radians(59.0)]):
        with pytest.raises(UnsafeCommandError, match="outside the limits"):
            mock.command(np.array(target))
    assert len(mock.received) == before
    mock.command(np.array([lim.upper for lim in SPEC.limits]))  # a limit itself is inside
    assert len(mock.received) == before + 1


def test_a_joint_a_hair_past_its_limit_activates_held_at_the_limit():
    # Inside the activation slack (arrival tolerance): the safety layer holds it at the limit,
    # which the backend accepts; on its own the backend refuses to hold it out there.
    arm, mock = make_safe_arm(start_deg=(110.2, 120.0))
    arm.configure()
    arm.activate()
    assert np.allclose(mock.received[-1], np.radians([110.0, 120.0]))
    bare = MockArm(SPEC, ManualClock(), start=np.radians([110.2, 120.0]))
    bare.configure()
    with pytest.raises(UnsafeCommandError, match=r"j1 target 110\.2000 deg outside the limits"):
        bare.activate()
    assert bare.state is LifecycleState.ERROR  # a failed transition: safe, until reset()
    bare.reset()
    assert bare.state is LifecycleState.UNCONFIGURED


# --- the motion state a stopped run keeps ----------------------------------------------------


def _moved(goal_deg=(80.0, 130.0)):
    arm, mock = make_safe_arm()
    arm.configure()
    arm.activate()
    arm.move_to(np.radians(goal_deg))
    return arm, mock


def test_a_motion_state_put_back_after_activation_takes_the_step_the_arm_would_have_taken():
    straight, straight_mock = _moved()
    motion = straight.motion()
    assert motion is not None and np.allclose(motion.setpoint, np.radians([80.0, 130.0]))
    straight.command(np.radians([100.0, 170.0]))
    expected = straight_mock.received[-1]

    stopped, _ = _moved()
    stopped.deactivate()
    stopped.activate()  # seeded from the measured position, sent "now": its first step is nothing
    assert not np.allclose(stopped.limit(np.radians([100.0, 170.0])).sent, expected)
    assert stopped.restore_motion(motion)
    assert stopped.setpoint.tolist() == list(motion.setpoint)
    stopped.command(np.radians([100.0, 170.0]))
    np.testing.assert_array_equal(stopped.arm.received[-1], expected)


def test_an_arm_moved_while_stopped_keeps_the_seed_of_where_it_stands():
    straight, _ = _moved()
    motion = straight.motion()
    moved, mock = _moved()
    moved.deactivate()
    mock.position = mock.position + np.radians([3.0, 0.0])  # pushed by hand meanwhile
    moved.activate()
    sent = len(mock.received)
    assert not moved.restore_motion(motion)
    np.testing.assert_allclose(moved.setpoint, mock.position)
    assert len(mock.received) == sent  # nothing was sent: nothing jumps


def test_a_send_time_from_another_clock_counts_as_now():
    straight, _ = _moved()
    motion = straight.motion()
    later, mock = _moved()
    later.deactivate()
    later.activate()
    future = type(motion)(motion.setpoint, motion.sent_at + 1e6)
    assert later.restore_motion(future)
    assert later._last_sent_time == mock.clock.now()


def test_a_motion_state_is_put_back_only_on_an_active_arm_and_only_inside_the_limits():
    arm, _ = _moved()
    motion = arm.motion()
    arm.deactivate()
    with pytest.raises(LifecycleError):
        arm.restore_motion(motion)
    arm.activate()
    outside = type(motion)((math.radians(20.0), motion.setpoint[1]), motion.sent_at)
    assert not arm.restore_motion(outside)
    assert not arm.restore_motion(type(motion)((motion.setpoint[0],), motion.sent_at))


def test_a_backend_without_a_line_has_no_line_counters(safe_arm):
    arm, _ = safe_arm
    assert arm.line_counters() == {}
