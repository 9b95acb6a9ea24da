"""The HAL arm contract (docs/ARCHITECTURE.md, "Contracts"), the same for every backend."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hal.errors import DeviceFault, EStopLatchedError, LifecycleError, UnsafeCommandError, WatchdogError
from hal.lifecycle import LifecycleState


def test_lifecycle_order_and_refusals(robot):
    arm = robot.arm
    assert arm.state is LifecycleState.UNCONFIGURED
    with pytest.raises(LifecycleError, match="cannot read while unconfigured"):
        arm.read()
    with pytest.raises(LifecycleError):
        arm.activate()
    arm.configure()
    assert arm.state is LifecycleState.INACTIVE
    state = arm.read()
    assert state.names == ("j1", "j2") and state.positions.shape == (2,)
    with pytest.raises(LifecycleError, match="cannot command while inactive"):
        arm.command(state.positions)
    with pytest.raises(LifecycleError):
        arm.move_to(state.positions)
    arm.activate()
    assert arm.state is LifecycleState.ACTIVE
    arm.command(state.positions)
    arm.deactivate()
    assert arm.state is LifecycleState.INACTIVE
    arm.close()
    assert arm.state is LifecycleState.CLOSED
    with pytest.raises(LifecycleError):
        arm.read()
    with pytest.raises(LifecycleError):
        arm.configure()


def test_activation_does_not_move_the_arm(robot):
    arm = robot.arm
    arm.configure()
    before = arm.read().positions
    arm.activate()
    assert np.allclose(arm.setpoint, before, atol=1e-9)
    arm.clock.sleep(0.3)
    after = arm.read().positions
    assert np.all(np.abs(after - before) < math.radians(0.3)), np.degrees(after - before)


def test_move_to_arrives_within_tolerance(active_arm):
    lower = np.array([lim.lower for lim in active_arm.limits])
    upper = np.array([lim.upper for lim in active_arm.limits])
    for fraction in (0.25, 0.75, 0.5):
        goal = lower + fraction * (upper - lower)
        result = active_arm.move_to(goal)
        assert not result.target.clipped and result.target.reasons == ()
        assert np.all(np.abs(result.state.positions - goal) <= active_arm.safety.arrival_tolerance)
        assert np.allclose(active_arm.read().positions, goal, atol=active_arm.safety.arrival_tolerance * 2)


def test_targets_outside_limits_are_clipped_and_say_so(active_arm):
    lim1, lim2 = active_arm.limits
    result = active_arm.move_to(np.array([lim1.upper + 0.5, lim2.lower - 0.5]))
    assert result.target.clipped
    assert np.allclose(result.target.sent, [lim1.upper, lim2.lower])
    text = " ".join(result.target.reasons)
    assert "j1" in text and "above limit" in text and "j2" in text and "below limit" in text
    assert np.all(np.abs(result.state.positions - result.target.sent) <= active_arm.safety.arrival_tolerance)


def test_one_command_is_rate_limited_and_reports_it(active_arm):
    here = active_arm.read().positions
    far = np.array([lim.upper for lim in active_arm.limits])
    active_arm.clock.sleep(active_arm.safety.control_period)
    result = active_arm.command(far)
    step = active_arm.safety.max_speed * active_arm.safety.control_period
    assert result.clipped and any("rate-limited" in r for r in result.reasons)
    assert np.all(np.abs(result.sent - here) <= step + 1e-9)
    active_arm.move_to(here)


def test_non_finite_commands_are_refused(active_arm):
    for bad in ([math.nan, 1.0], [1.0, math.inf], [-math.inf, 0.0]):
        with pytest.raises(UnsafeCommandError, match="non-finite"):
            active_arm.command(np.array(bad))
    with pytest.raises(UnsafeCommandError, match="2 positions"):
        active_arm.command(np.array([1.0, 1.0, 1.0]))


def test_estop_latches_until_reset_and_reactivation(active_arm):
    active_arm.estop()
    here = active_arm.read().positions
    with pytest.raises(EStopLatchedError):
        active_arm.command(here)
    with pytest.raises(EStopLatchedError):
        active_arm.move_to(here)
    with pytest.raises(EStopLatchedError):
        active_arm.activate()
    active_arm.reset_estop()
    assert active_arm.state is LifecycleState.INACTIVE
    with pytest.raises(LifecycleError):
        active_arm.command(here)
    active_arm.activate()
    active_arm.move_to(here)


def test_watchdog_stops_a_stalled_motion(active_arm):
    far = np.array([lim.upper for lim in active_arm.limits])
    active_arm.clock.sleep(active_arm.safety.control_period)
    active_arm.command(far)  # mid-motion: the set-point is still ramping
    active_arm.clock.sleep(active_arm.safety.watchdog_timeout * 1.5)
    with pytest.raises(WatchdogError, match="watchdog"):
        active_arm.command(far)
    assert active_arm.trips == 1
    assert active_arm.state is LifecycleState.INACTIVE
    active_arm.activate()
    active_arm.move_to(active_arm.read().positions)


def test_an_idle_arm_does_not_trip_the_watchdog(active_arm):
    active_arm.move_to(active_arm.read().positions)
    active_arm.clock.sleep(active_arm.safety.watchdog_timeout * 2)
    assert not active_arm.poll_watchdog()
    active_arm.command(active_arm.read().positions)


def test_held_joints_are_reported_and_stay_put(active_arm):
    held = active_arm.spec.held
    assert set(held) == {"j3", "j4", "j5", "j6"}
    active_arm.move_to(np.array([lim.lower + 0.3 * lim.span for lim in active_arm.limits]))
    state = active_arm.read()
    assert set(state.held) == set(held)
    for name, hold in held.items():
        assert abs(state.held[name] - hold) <= active_arm.safety.hold_tolerance
    checked = active_arm.check_held()
    assert checked.keys() == held.keys()
    assert all(abs(checked[name] - state.held[name]) <= active_arm.safety.hold_tolerance for name in held)


def test_timestamps_advance(active_arm):
    first = active_arm.read().timestamp
    active_arm.clock.sleep(0.05)
    assert active_arm.read().timestamp > first


def test_below_the_safety_layer_nothing_clips(active_arm):
    backend = active_arm.arm  # the backend's own Arm, under the safety layer
    lim1, lim2 = active_arm.limits
    for outside in ([lim1.upper + math.radians(1.0), lim2.lower + 0.1],
                    [lim1.lower + 0.1, lim2.lower - math.radians(1.0)]):
        with pytest.raises(UnsafeCommandError, match="outside"):
            backend.command(np.array(outside))
    # A target the safety layer clipped to a limit is that limit exactly: after the backend's
    # unit conversion (radians to counts or ticks) it must still be accepted.
    backend.command(np.array([lim1.upper, lim2.lower]))
    backend.command(np.array([lim1.lower, lim2.upper]))


def _fails_half_way(monkeypatch, device, hook: str) -> None:
    """The device's own `hook` runs whole (drives switched on, torque on), then the
    transition fails: the worst moment, with the devices half-enabled."""
    real = getattr(device, hook)

    def half_way() -> None:
        real()
        raise DeviceFault(device.device_name, f"{hook}: the last drive refused (injected)")

    monkeypatch.setattr(device, hook, half_way)


def _assert_safe_in_error(robot) -> None:
    arm = robot.arm
    assert arm.state is LifecycleState.ERROR
    assert not arm.arm.enabled
    powered = getattr(robot, "powered", None)  # what the (emulated) device itself says
    if powered is not None:
        assert not powered(), "a failed transition left the power stage on"
    for refused in (lambda: arm.command(np.zeros(2)), arm.read, arm.activate, arm.configure, arm.deactivate):
        with pytest.raises(LifecycleError, match="while error"):
            refused()


def test_a_failed_activation_leaves_the_devices_safe_in_error_until_reset(robot, monkeypatch):
    arm = robot.arm
    arm.configure()
    _fails_half_way(monkeypatch, arm.arm, "_on_activate")
    with pytest.raises(DeviceFault, match="injected"):
        arm.activate()
    _assert_safe_in_error(robot)
    monkeypatch.undo()  # the drive answers again
    arm.reset()
    assert arm.state is LifecycleState.UNCONFIGURED
    arm.configure()
    arm.activate()
    start = arm.read().positions
    goal = np.clip(start + np.radians([3.0, -3.0]), *np.array([[lim.lower for lim in arm.limits],
                                                               [lim.upper for lim in arm.limits]]))
    assert np.allclose(arm.move_to(goal).state.positions, goal, atol=math.radians(1.0))


def test_a_failed_configure_is_an_error_too_and_reset_starts_afresh(robot, monkeypatch):
    arm = robot.arm
    _fails_half_way(monkeypatch, arm.arm, "_on_configure")
    with pytest.raises(DeviceFault, match="injected"):
        arm.configure()
    _assert_safe_in_error(robot)
    with pytest.raises(LifecycleError, match="cannot reset while"):
        robot.camera.reset()  # only a device in error resets
    monkeypatch.undo()
    arm.reset()
    arm.configure()
    arm.activate()
    assert arm.state is LifecycleState.ACTIVE
