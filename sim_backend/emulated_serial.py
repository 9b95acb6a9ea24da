"""Registry entry of the `serial-emu` backend: the real Dynamixel arm code driving PyBullet.

    DynamixelArm --pyserial--> pty --> DynamixelChainEmulator --ServoBridge--> SimWorld arm

A SimWorld is built as the `sim` backend builds it, and a chain of emulated X-series servos
(`[sim.dynamixel] models`, one model per id; XM430-W350 by default) is served on a
pseudo-terminal. The servos ARE the sim arm: on every step of simulated time
(`BridgedClock.sleep`) the bridge sends the emulator's goal positions of the two active
servos to the arm's motors, steps the physics, and writes the measured joints (active and
held) back as the servos' present positions. The arm talks to the pty with the same
protocol code, retries and fault handling as on the real line.

Determinism: the emulator's clock is simulated time, the bridge only acts on clock steps,
and before each step it waits until the emulator has handled every frame the host wrote
(sync writes have no reply, so without that wait a goal could land one step late). The
client's reply timeouts stay in wall time; a reply that misses one is retried, which changes
counters but not the motion, so a run is repeatable step for step.

Config: the `[sim]` section as for `sim`, plus `[sim.dynamixel]` (ids and calibration as in
`[serial]`, seeded line faults, whether the firmware has Fast Sync Read, and encoder offsets
that the arm's homing must cancel: the bridge speaks the joints' true ticks, the servos add
their encoder and Homing Offset as real ones do). `fault_seed` seeds the faults of a run's first session;
a resumed session and the evaluation draw theirs afresh (`hal.truth.FaultDrills.fresh_noise`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import serial

from firmware_iface.dynamixel import DynamixelChainEmulator, LineFaults
from firmware_iface.dynamixel.models import MODEL_NAMES
from hal.lab.dynamixel_arm import DynamixelArm, JointCalibration
from hal.lab.servo_chain_arm import ServoChainArm
from hal.registry import Robot, RobotSpec
from hal.safety import SafeArm
from sim_backend.backend import assemble
from sim_backend.clock import SimClock
from sim_backend.demonstrator import ScriptedDemonstrator
from sim_backend.options import ChainEmulatorOptions as EmulatorOptions
from sim_backend.options import Options
from sim_backend.resume import SimResumable
from sim_backend.robots import EmulatedRobot
from sim_backend.world import SimWorld

__all__ = ["EmulatorOptions", "Options", "ServoBridge", "open_bridged_robot", "open_robot"]


class _FrameCounter:
    """Opens the host's port and counts the frames written to it (the client writes one per call)."""

    def __init__(self) -> None:
        self.written = 0

    def open(self, url: str, **kwargs: Any) -> serial.SerialBase:
        port = serial.serial_for_url(url, **kwargs)
        write = port.write

        def counted(data: bytes) -> int | None:
            n = write(data)
            self.written += 1
            return n

        port.write = counted
        return port


class ServoBridge:
    """Couples the emulated servos to the sim arm, one clock step at a time."""

    barrier_timeout_s = 2.0

    def __init__(
        self,
        world: SimWorld,
        emulator: Any,  # a serial chain emulator: Dynamixel's or Feetech's
        calibration: tuple[JointCalibration, ...],
        frames: _FrameCounter,
    ) -> None:
        self.world, self.emulator, self.frames = world, emulator, frames
        n = len(world.spec.arm.joint_names)
        self.active, self.held = calibration[:n], calibration[n:]
        self.held_names = tuple(world.spec.arm.held)
        self.steps = 0
        self.push_present()

    def wait_for_host(self) -> None:
        """Until the emulator has handled every frame the host has written."""
        if not self.emulator.wait_until_handled(self.frames.written, self.barrier_timeout_s):
            raise RuntimeError(
                f"servo bridge: the emulator on {self.emulator.port} handled "
                f"{self.emulator.handled} of {self.frames.written} host frames within "
                f"{self.barrier_timeout_s} s"
            )

    def pull_goals(self) -> None:
        """The active servos' goals to the arm's motors; a servo without torque holds where it is."""
        self.wait_for_host()
        measured, _ = self.world.arm.read()
        targets = np.array(measured, dtype=float)
        with self.emulator.lock:
            for k, cal in enumerate(self.active):
                servo = self.emulator.servo(cal.id)
                if servo.get("torque_enable") and not servo.hardware_error and not servo.stuck:
                    targets[k] = cal.to_radians(servo.goal_joint_ticks())
        self.world.arm.drive(targets)

    def push_present(self) -> None:
        """The arm's measured joints as where the servos' joints are (their present positions
        add the encoder and homing offsets)."""
        active, held = self.world.arm.read()
        with self.emulator.lock:
            for cal, q in zip(self.active, active):
                self.emulator.set_joint_ticks(cal.id, cal.to_ticks(float(q)))
            for cal, name in zip(self.held, self.held_names):
                self.emulator.set_joint_ticks(cal.id, cal.to_ticks(float(held[name])))


class BridgedClock(SimClock):
    """Simulated time whose every step passes through the servo bridge."""

    def __init__(self, world: SimWorld, bridge: ServoBridge) -> None:
        super().__init__(world)
        self.bridge = bridge

    def sleep(self, seconds: float) -> None:
        self.bridge.pull_goals()
        super().sleep(seconds)
        self.bridge.steps += 1
        self.bridge.push_present()


class _BridgedResumable(SimResumable):
    """Snapshots as in `sim`; after a restore the servos report where the world put the arm."""

    def __init__(self, world: SimWorld, demonstrator: ScriptedDemonstrator, bridge: ServoBridge) -> None:
        super().__init__(world, demonstrator)
        self.bridge = bridge

    def restore(self, snapshot: dict[str, Any]) -> None:
        super().restore(snapshot)
        self.bridge.push_present()


def open_robot(spec: RobotSpec, options: Options) -> Robot:
    """A sim world whose arm is reached over Protocol 2.0 on a pty; devices come back unconfigured."""
    chain = options.dynamixel

    def emulator(world: SimWorld) -> DynamixelChainEmulator:
        return DynamixelChainEmulator(
            chain.ids,
            models=[MODEL_NAMES[name] for name in chain.models],
            clock=lambda: world.time,
            faults=LineFaults(drop_p=chain.drop_p, corrupt_p=chain.corrupt_p, seed=chain.fault_seed),
            fast_sync_read=chain.fast_sync_read,
            encoder_offset_ticks=dict(zip(chain.ids, chain.encoder_offset_ticks)),
        )

    return open_bridged_robot(spec, options, emulator, DynamixelArm, chain.arm_kwargs(), "serial-emu")


def open_bridged_robot(
    spec: RobotSpec,
    options: Options,
    make_emulator: Callable[[SimWorld], Any],
    arm_class: type[ServoChainArm],
    arm_kwargs: dict[str, Any],
    backend_name: str,
) -> Robot:
    """A sim world whose arm is `arm_class` on the pty of the emulated chain `make_emulator`
    builds for it, the servos bridged to the sim arm (shared by every emulated serial chain)."""
    world = SimWorld(spec, options)
    emulator: Any = None
    try:
        emulator = make_emulator(world)
        frames = _FrameCounter()
        servo_arm = arm_class(
            spec.arm,
            emulator.port,
            open_port=frames.open,
            name=f"{backend_name}-arm {emulator.port}",
            identity_port="emulated",
            **arm_kwargs,
        )
        bridge = ServoBridge(world, emulator, servo_arm.calibration, frames)
        line = emulator.faults

        def line_goes_silent() -> None:  # [sim] fail_arm_at_tick: no servo answers any more
            line.drop_p = 1.0

        world.faults.on_arm_failure.append(line_goes_silent)
        # The line's noise is not part of the world: a session that repeats an earlier one's
        # work draws it afresh, or a reply lost there would be lost again on every resume.
        world.faults.on_fresh_noise.append(line.reseed)
        clock = BridgedClock(world, bridge)
        servo_arm.clock = clock
        emulator.start()
        arm = SafeArm(servo_arm, spec.safety)

        def close() -> None:
            emulator.close()
            world.close()

        return assemble(
            spec,
            options,
            world,
            clock,
            arm,
            close=close,
            resumable=lambda w, d: _BridgedResumable(w, d, bridge),
            moved_by_hand=bridge.push_present,
            # Torque on, as the servos themselves report it (both families: 1 is on).
            powered=lambda: any(servo.get("torque_enable") == 1 for servo in emulator.servos),
            robot=EmulatedRobot, emulator=emulator, lab_arm=servo_arm, bridge=bridge,
        )
    except Exception:
        if emulator is not None:
            emulator.close()
        world.close()
        raise
