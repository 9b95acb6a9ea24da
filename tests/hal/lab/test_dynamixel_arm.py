"""DynamixelArm against the emulated servo chain on a pty: limits, wire traffic, faults."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_iface.dynamixel import XM430_W350, DynamixelChainEmulator, LineFaults
from firmware_iface.dynamixel.models import MODEL_NAMES, by_name
from hal.clock import ManualClock
from hal.config_schema import ConfigError, validate
from hal.errors import DeviceFault, EStopLatchedError, HalError, UnsafeCommandError
from hal.lab.dynamixel_arm import DynamixelArm
from hal.lab.serial_options import DEFAULT_ZERO_OFFSETS, Options, ServoLimits
from hal.lab.serial_robot import open_arm, open_robot
from hal.registry import RobotSpec
from hal.safety import SafeArm
from hal.spec import CameraSpec
from tests.hal.conftest import SAFETY, SPEC
from tests.timing import wait_until

IDS = (1, 2, 3, 4, 5, 6)
DIRECTIONS = (1, -1, 1, 1, -1, 1)  # one active joint mounted the other way round
OFFSETS = (1024, 3413, 2048, 2048, 2048, 2048)  # J2 reversed: 60..180 deg -> ticks 2730..1365


class DropNext(LineFaults):
    """Drops the next `n` replies, then none."""

    def __init__(self, n: int) -> None:
        super().__init__()
        self.n = n

    def apply(self, frame: bytes) -> tuple[bytes | None, float]:
        if self.n > 0:
            self.n -= 1
            self.injected["dropped"] += 1
            return None, 0.0
        return frame, 0.0


def make(clock: ManualClock, **kwargs):
    emulator = DynamixelChainEmulator(IDS, clock=clock.now).start()
    arm = DynamixelArm(
        SPEC, emulator.port, ids=IDS, zero_offset_ticks=OFFSETS, directions=DIRECTIONS,
        timeout_s=kwargs.pop("timeout_s", 0.05), clock=clock, **kwargs,
    )
    return emulator, arm


@pytest.fixture
def chain():
    clock = ManualClock()
    emulator, arm = make(clock)
    safe = SafeArm(arm, SAFETY)
    yield emulator, arm, safe, clock
    safe.close()
    emulator.close()


@pytest.fixture
def active(chain):
    emulator, arm, safe, clock = chain
    safe.configure()
    safe.activate()
    return chain


def holds(emulator, ids) -> bool:
    """Goal == present on `ids`, once the emulator has handled the (reply-less) sync write."""
    def held() -> bool:
        servos = [emulator.servo(i) for i in ids]
        return all(s.get("goal_position") == s.get("present_position") for s in servos)
    return wait_until(held, changed=emulator.changed)


def ticks(device_id: int, radians: float) -> float:
    i = IDS.index(device_id)
    return OFFSETS[i] + DIRECTIONS[i] * radians * 4096 / (2 * math.pi)


def calibrated_ticks(device_id: int) -> tuple[int, int]:
    i = IDS.index(device_id)
    if i < 2:
        lim = SPEC.limits[i]
        low, high = lim.lower, lim.upper
    else:
        hold = list(SPEC.held.values())[i - 2]
        low, high = hold - math.radians(2), hold + math.radians(2)
    a, b = sorted((ticks(device_id, low), ticks(device_id, high)))
    return math.ceil(a - 1e-9), math.floor(b + 1e-9)


def test_configure_writes_the_calibrated_limits_into_the_servos(chain):
    emulator, arm, safe, _ = chain
    safe.configure()
    for device_id in IDS:
        servo = emulator.servo(device_id)
        limits = (servo.get("min_position_limit"), servo.get("max_position_limit"))
        assert limits == calibrated_ticks(device_id)
        assert servo.get("operating_mode") == 3 and servo.get("torque_enable") == 0
    assert calibrated_ticks(2) == (1365, 2730)  # the reversed joint's range, rounded inward
    # Servos at their centre tick: J1 = 90 deg, J2 (reversed, zero at 3413) = 120 deg.
    state = safe.read()
    assert np.allclose(np.degrees(state.positions), [90.0, 120.0], atol=0.1)
    assert state.held == pytest.approx({"j3": 0.0, "j4": 0.0, "j5": 0.0, "j6": 0.0})


def test_activation_turns_torque_on_and_holds_each_joint(active):
    emulator, arm, safe, _ = active
    for device_id in IDS:
        servo = emulator.servo(device_id)
        assert servo.get("torque_enable") == 1
        assert servo.get("goal_position") == servo.get("present_position")
    safe.deactivate()
    assert all(emulator.servo(i).get("torque_enable") == 0 for i in IDS)


def test_one_sync_read_and_one_sync_write_per_cycle(active):
    emulator, arm, safe, clock = active
    before = arm.stats.requests
    clock.sleep(0.01)
    safe.command(safe.read().positions + 0.005)
    assert arm.stats.requests - before == 2  # one sync read (the SafeArm read) + one sync write


def test_move_to_through_the_protocol_arrives(active):
    emulator, arm, safe, _ = active
    goal = np.radians([60.0, 150.0])
    result = safe.move_to(goal)
    assert np.all(np.abs(result.state.positions - goal) <= SAFETY.arrival_tolerance)
    assert emulator.servo(2).get("goal_position") == round(ticks(2, goal[1]))


OPERATION = st.one_of(
    st.tuples(st.just("command"), st.tuples(st.floats(-10, 10), st.floats(-10, 10))),
    st.tuples(st.just("move_to"), st.tuples(st.floats(-4, 4), st.floats(-4, 4))),
    st.tuples(st.just("wait"), st.floats(0.0, 0.3)),
    st.tuples(st.just("estop"), st.none()),
    st.tuples(st.just("reset"), st.none()),
)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(OPERATION, max_size=12))
def test_nothing_outside_the_calibrated_limits_reaches_the_wire(operations):
    clock = ManualClock()
    emulator, arm = make(clock)
    safe = SafeArm(arm, SAFETY)
    try:
        safe.configure()
        safe.activate()
        for op, arg in operations:
            try:
                if op == "command":
                    clock.sleep(SAFETY.control_period)
                    safe.command(np.array(arg))
                elif op == "move_to":
                    safe.move_to(np.array(arg), timeout=1.0)
                elif op == "wait":
                    clock.sleep(arg)
                    safe.poll_watchdog()
                elif op == "estop":
                    safe.estop()
                else:
                    safe.reset_estop()
                    safe.activate()
            except (HalError, EStopLatchedError):
                pass
        assert emulator.goal_log, "activation writes goals"
        for record in emulator.goal_log:
            low, high = calibrated_ticks(record.id)
            assert low <= record.received <= high, record
    finally:
        safe.close()
        emulator.close()


def test_a_dropped_reply_is_retried_and_counted(active):
    emulator, arm, safe, _ = active
    emulator.faults = DropNext(1)
    state = safe.read()
    assert state.positions.shape == (2,)
    assert arm.stats.timeouts == 1 and arm.stats.retries == 1 and arm.stats.failures == 0
    assert arm.fault is None


def test_a_silent_line_is_a_device_fault_naming_port_and_id_and_stops_the_arm(active):
    emulator, arm, safe, clock = active
    safe.move_to(np.radians([80.0, 130.0]))
    emulator.faults = DropNext(10**6)
    with pytest.raises(DeviceFault) as caught:
        safe.read()
    text = str(caught.value)
    assert emulator.port in text and "no reply" in text and "servo ids [1, 2, 3, 4, 5, 6]" in text
    assert arm.stats.failures >= 1 and arm.stats.retries >= 2
    assert arm.counters.sync_read_fallbacks == 1
    assert arm.fault is not None and arm.counters.device_faults == 1
    # Stopped: the (reply-less) sync write put every active goal on its present position.
    assert holds(emulator, (1, 2))
    with pytest.raises(DeviceFault, match="reactivate"):
        safe.command(np.radians([80.0, 130.0]))


def test_one_silent_servo_is_named(active):
    emulator, arm, safe, _ = active
    emulator.servo(4)._set("status_return_level", 0)  # answers pings only: silent to reads
    with pytest.raises(DeviceFault, match=r"servo id 4 on .*: no reply to sync read") as caught:
        safe.read()
    assert emulator.port in str(caught.value)


def test_corrupted_replies_past_the_retries_are_a_checksum_fault(active):
    emulator, arm, safe, _ = active
    emulator.faults = LineFaults(corrupt_p=1.0)
    with pytest.raises(DeviceFault, match="checksum") as caught:
        safe.read()
    assert emulator.port in str(caught.value)
    assert arm.stats.checksum_errors >= 3 and arm.stats.failures >= 1


def test_an_overload_is_a_device_fault_naming_port_id_and_cause(active):
    emulator, arm, safe, clock = active
    emulator.inject_hardware_error(2)
    with pytest.raises(DeviceFault) as caught:
        safe.move_to(np.radians([70.0, 150.0]))
    text = str(caught.value)
    assert emulator.port in text and "servo id 2" in text and "overload" in text
    assert holds(emulator, (1,))  # the other joint holds
    assert emulator.servo(2).get("torque_enable") == 0  # the servo itself dropped torque
    safe.deactivate()
    with pytest.raises(DeviceFault, match="servo id 2.*(overload|latched hardware error)"):
        safe.activate()


def test_a_stuck_joint_is_a_device_fault_and_the_arm_holds(active):
    emulator, arm, safe, clock = active
    emulator.set_stuck(1)
    with pytest.raises(DeviceFault) as caught:
        safe.move_to(np.radians([40.0, 120.0]))
    text = str(caught.value)
    assert emulator.port in text and "servo id 1" in text and "stuck" in text
    assert holds(emulator, (1, 2))
    assert clock.now() < 2.0  # found by following-error supervision, not by the move timeout


MIXED = ("XM540-W270", "XM540-W270", "XL430-W250", "XC430-W150", "XL330-M288", "XH430-W350")
LIMITS = ServoLimits(velocity_limit_deg_s=90.0, current_limit_a=1.0, pwm_limit_percent=50.0)


def chain_of(names, clock: ManualClock) -> DynamixelChainEmulator:
    return DynamixelChainEmulator(IDS, clock=clock.now, models=[by_name(n) for n in names]).start()


@pytest.mark.parametrize("name", list(MODEL_NAMES))
def test_every_model_is_configured_by_its_own_table(name):
    clock = ManualClock()
    emulator = chain_of([name] * 6, clock)
    arm = DynamixelArm(SPEC, emulator.port, ids=IDS, zero_offset_ticks=OFFSETS, directions=DIRECTIONS,
                       timeout_s=0.05, clock=clock, servo_limits=LIMITS)
    try:
        arm.configure()
        spec = by_name(name)
        assert arm.identity()["arm"] == f"dynamixel {name}" and arm.models[1] is spec
        servo = emulator.servo(1)
        # 90 deg/s = 15 rev/min = 65 units of 0.229 rev/min; 50 % = 442 units of 0.113 %.
        assert (servo.get("velocity_limit"), servo.get("pwm_limit")) == (65, 442)
        if spec.has_current:  # 1 A in the model's own unit: 2.69 mA (371), or 1 mA on the XL330
            assert servo.get("current_limit") == (1000 if name == "XL330-M288" else 371)
            assert "left off" not in arm.negotiated()["limits id 1"]
        else:
            assert arm.negotiated()["limits id 1"] == (f"{name}: velocity_limit 65 (90 deg/s); pwm_limit 442 (50 %); "
                                                      f"current limit left off: the {name} has no current control")
        assert (servo.get("min_position_limit"), servo.get("max_position_limit")) == arm.limit_ticks[1]
    finally:
        arm.close()
        emulator.close()


def test_a_mixed_chain_runs_and_homes_each_servo_by_its_own_table():
    clock = ManualClock()
    emulator = chain_of(MIXED, clock)
    arm = DynamixelArm(SPEC, emulator.port, ids=IDS, zero_offset_ticks=OFFSETS, directions=DIRECTIONS,
                       timeout_s=0.05, clock=clock)
    safe = SafeArm(arm, SAFETY)
    try:
        safe.configure()
        assert arm.identity()["arm"] == "dynamixel " + ",".join(MIXED)
        assert arm.identity()["arm.models"] == "1120,1120,1060,1070,1200,1000"
        assert [arm.client.spec_for(i).name for i in IDS] == list(MIXED)
        safe.activate()
        goal = np.radians([50.0, 150.0])
        result = safe.move_to(goal)  # each servo moves at its own model's velocity limit
        assert np.all(np.abs(result.state.positions - goal) <= SAFETY.arrival_tolerance)
        safe.deactivate()
        records = arm.home({"j1": math.radians(90.0), "j2": math.radians(180.0)})
        assert [r.where for r in records] == ["Homing Offset (address 20)"] * 2
    finally:
        safe.close()
        emulator.close()


def test_an_unknown_model_is_refused_naming_id_number_and_the_models_known():
    clock = ManualClock()
    stranger = replace(XM430_W350, name="XW999", model_number=9999)
    emulator = DynamixelChainEmulator(IDS, clock=clock.now, models=[XM430_W350, stranger] + [XM430_W350] * 4)
    emulator.start()
    try:
        arm = DynamixelArm(SPEC, emulator.port, ids=IDS, zero_offset_ticks=OFFSETS, directions=DIRECTIONS,
                           timeout_s=0.05, clock=clock)
        refusal = (r"servo id 2 on .* is model 9999, which this build does not know; "
                   r"known: 1020 \(XM430-W350\), 1030 \(XM430-W210\), .*1200 \(XL330-M288\)$")
        with pytest.raises(DeviceFault, match=refusal):
            arm.configure()
        assert arm.client is None  # the port was closed again
    finally:
        emulator.close()


def test_a_limit_beyond_one_models_range_is_refused_naming_servo_model_and_range():
    clock = ManualClock()
    # 2000 deg/s is 1455 units: within the XL330's 0..2047, beyond the XM430's 0..1023.
    emulator = chain_of(["XL330-M288"] + ["XM430-W350"] * 5, clock)
    arm = DynamixelArm(SPEC, emulator.port, ids=IDS, zero_offset_ticks=OFFSETS, directions=DIRECTIONS,
                       timeout_s=0.05, clock=clock, servo_limits=ServoLimits(velocity_limit_deg_s=2000.0))
    try:
        with pytest.raises(DeviceFault, match=r"servo id 2 \(XM430-W350\) on .*: velocity_limit 2000 deg/s is 1455 "
                                              r"units, outside the 0..1023 its e-manual allows"):
            arm.configure()
        assert emulator.servo(1).get("velocity_limit") == 1455
    finally:
        arm.close()
        emulator.close()


def test_a_missing_port_is_a_device_fault_naming_it():
    arm = DynamixelArm(SPEC, "/dev/serial/by-id/no-such-adapter", timeout_s=0.05,
                       zero_offset_ticks=DEFAULT_ZERO_OFFSETS)
    with pytest.raises(DeviceFault, match="no-such-adapter"):
        arm.configure()


ROBOT = RobotSpec(
    arm=SPEC, safety=SAFETY, camera=CameraSpec(), pointing=None, rest_pose=(1.2, 2.0)  # type: ignore[arg-type]
)


def test_serial_options_are_checked_at_the_edge():
    assert Options().baudrate == 57600
    with pytest.raises(ConfigError, match=r"serial\.baudrate: 9600 is not a Dynamixel"):
        validate(Options, {"baudrate": 9600}, "pointing.toml", prefix="serial")
    with pytest.raises(ConfigError, match=r"serial\.direction"):
        validate(Options, {"direction": [1, 1, 0, 1, 1, 1]}, "pointing.toml", prefix="serial")
    with pytest.raises(ConfigError, match=r"serial\.ids"):
        validate(Options, {"ids": [1, 1, 3, 4, 5, 6]}, "pointing.toml", prefix="serial")
    with pytest.raises(ConfigError, match=r"serial\.current_limit_a"):
        validate(Options, {"current_limit_a": -1.0}, "pointing.toml", prefix="serial")
    assert Options().arm_kwargs()["servo_limits"] == ServoLimits()
    chosen = validate(Options, {"velocity_limit_deg_s": 90, "pwm_limit_percent": 50}, "pointing.toml", prefix="serial")
    assert chosen.arm_kwargs()["servo_limits"] == ServoLimits(90.0, None, 50.0)


def test_serial_open_robot_is_the_lab_robot_arm_camera_and_person(tmp_path):
    import cv2

    from hal.lab.file_camera import FileCamera
    from hal.lab.keyboard_demonstrator import KeyboardDemonstrator

    video = tmp_path / "table.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0,
                             (ROBOT.camera.width, ROBOT.camera.height))
    for i in range(5):
        frame = np.full((ROBOT.camera.height, ROBOT.camera.width, 3), 255, np.uint8)
        cv2.circle(frame, (100 + 10 * i, 120), 15, (0, 128, 255), -1)
        writer.write(frame)
    writer.release()
    emulator = DynamixelChainEmulator(IDS).start()
    try:
        options = validate(Options, {"port": emulator.port, "baudrate": 1000000,
                                     "camera": {"kind": "file", "path": str(video), "realtime": False}},
                           "pointing.toml", prefix="serial")
        robot = open_robot(ROBOT, options)
        try:
            assert isinstance(robot.camera, FileCamera)
            assert isinstance(robot.demonstrator, KeyboardDemonstrator)
            robot.arm.configure()
            robot.camera.configure()
            assert robot.camera.read().image.shape == (ROBOT.camera.height, ROBOT.camera.width, 3)
            assert robot.arm.read().positions.shape == (2,)
        finally:
            robot.close()
    finally:
        emulator.stop()
    with pytest.raises(ConfigError, match=r"serial\.camera"):
        validate(Options, {"camera": {"kind": "gopro"}}, "pointing.toml", prefix="serial")


def test_open_arm_runs_the_real_arm_with_a_wall_clock_watchdog():
    emulator = DynamixelChainEmulator(IDS).start()  # wall-clock servos
    try:
        arm = open_arm(ROBOT, Options(port=emulator.port, baudrate=1000000))
        assert arm._thread is not None and arm._thread.is_alive()
        arm.configure()
        arm.activate()
        here = arm.read().positions
        arm.move_to(here + math.radians(2.0), timeout=2.0)
        arm.close()
        assert all(emulator.servo(i).get("torque_enable") == 0 for i in IDS)
    finally:
        emulator.close()


def test_identity_names_port_ids_models_and_firmware_the_same_before_and_after_configure():
    clock = ManualClock()
    emulator, arm = make(clock)
    other = DynamixelArm(SPEC, emulator.port, ids=IDS, zero_offset_ticks=OFFSETS, directions=DIRECTIONS,
                         timeout_s=0.05, clock=clock)
    try:
        before = arm.identity()  # pinged on a port opened for it
        assert before == {
            "arm": "dynamixel XM430-W350", "arm.port": emulator.port, "arm.baudrate": "57600",
            "arm.ids": "1,2,3,4,5,6", "arm.models": ",".join(["1020"] * 6),
            "arm.firmware": ",".join([str(emulator.servo(1).get("firmware_version"))] * 6),
        }
        arm.configure()
        assert arm.identity() == before == other.identity()
        emulator.servo(3)._set("firmware_version", emulator.servo(3).get("firmware_version") + 1)
        changed = DynamixelArm(SPEC, emulator.port, ids=IDS, zero_offset_ticks=OFFSETS,
                               directions=DIRECTIONS, timeout_s=0.05, clock=clock).identity()
        assert changed["arm.firmware"] != before["arm.firmware"]
        assert {k for k in before if changed[k] != before[k]} == {"arm.firmware"}
    finally:
        arm.close()
        emulator.close()


def test_identity_of_an_absent_chain_is_a_device_fault_naming_the_port(tmp_path):
    arm = DynamixelArm(SPEC, str(tmp_path / "no-such-port"), ids=IDS, timeout_s=0.02)
    with pytest.raises(DeviceFault, match="no-such-port"):
        arm.identity()


def test_serial_emu_identity_is_stable_across_runs():
    from tests.pointing.run_helpers import open_backend_named

    seen = []
    for _ in range(2):
        with open_backend_named("serial-emu") as robot:
            seen.append(robot.identity())
            assert robot.emulator.port not in seen[-1].values()
    assert seen[0] == seen[1] and seen[0]["arm.port"] == "emulated" and seen[0]["backend"] == "serial-emu"


def _goals_after(emulator, count: int) -> list:
    """The goal records beyond the first `count`, once the (reply-less) sync write is served."""
    wait_until(lambda: len(emulator.goal_log) > count, changed=emulator.changed)
    return emulator.goal_log[count:]


def test_below_the_safety_layer_a_goal_outside_the_limits_is_refused(active):
    emulator, arm, safe, _ = active
    before = len(emulator.goal_log)
    lim1, lim2 = SPEC.limits
    for target in ([lim1.upper + math.radians(1.0), lim2.lower + 0.1],
                   [lim1.lower + 0.1, lim2.upper + math.radians(1.0)],
                   [lim1.lower - 0.5, lim2.lower - 0.5]):
        with pytest.raises(UnsafeCommandError, match="outside its limits"):
            arm.command(np.array(target))
    safe.read()  # a round trip: any goal written would have been served by now
    assert len(emulator.goal_log) == before  # nothing reached the wire
    assert arm.fault is None and arm.counters.device_faults == 0  # a refusal is not a fault


def test_a_goal_clipped_to_a_limit_lands_on_the_servos_limit_tick(active):
    emulator, arm, _, _ = active
    # J1's limits map to ticks 1365.3 and 2275.6: nearest ticks 1365 and 2276, one past the
    # inward-rounded registers 1366 and 2275. A clipped target is sent as the register's tick.
    assert calibrated_ticks(1) == (1366, 2275)
    for target, expected in (([lim.lower for lim in SPEC.limits], (1366, 2730)),
                             ([lim.upper for lim in SPEC.limits], (2275, 1365))):
        count = len(emulator.goal_log)
        arm.command(np.array(target))
        records = _goals_after(emulator, count)
        assert [(r.id, r.received) for r in records] == list(zip((1, 2), expected, strict=True))
        assert all(r.applied == r.received for r in records)  # inside the servo's own limits


def test_calls_that_must_not_wait_ask_for_no_retries_and_never_change_the_clients(monkeypatch):
    import hal.lab.dynamixel_arm as dynamixel_arm
    from firmware_iface.dynamixel import DynamixelClient

    changes: list[int] = []

    class WatchedClient(DynamixelClient):
        def __setattr__(self, name, value):
            if name == "retries" and "url" in self.__dict__:  # set after the constructor
                changes.append(value)
            super().__setattr__(name, value)

    monkeypatch.setattr(dynamixel_arm, "DynamixelClient", WatchedClient)
    clock = ManualClock()
    emulator, arm = make(clock)
    safe = SafeArm(arm, SAFETY)
    try:
        safe.configure()
        safe.activate()
        assert isinstance(arm.client, WatchedClient)
        emulator.faults = DropNext(10**6)  # the line goes dead
        stats = arm.stats
        retries, timeouts = stats.retries, stats.timeouts
        safe.estop()  # a stop: one sync read, not retried
        assert (stats.retries, stats.timeouts) == (retries, timeouts + 1)
        safe.reset_estop()  # deactivates: a stop again, then torque off, best effort, not retried
        assert stats.retries == retries and stats.timeouts == timeouts + 2 + len(IDS)
        assert arm.client.retries == 2 and changes == []
    finally:
        safe.close()
        emulator.close()
