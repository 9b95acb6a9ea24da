"""Registry entry of the `feetech-emu` backend: the real Feetech arm code driving PyBullet.

    FeetechArm --pyserial--> pty --> FeetechChainEmulator --ServoBridge--> SimWorld arm

As `serial-emu` (`sim_backend.emulated_serial`, whose bridge, clock and resume this shares),
with a chain of emulated STS3215 servos: the servos are the sim arm, and the arm talks to
the pty with the same Feetech protocol code, retries and fault handling as on the real line.
Config: the `[sim]` section as for `sim`, plus `[sim.feetech]` (ids and calibration as in
`[feetech]`, seeded line faults, and encoder offsets the arm's homing must cancel).
"""

from __future__ import annotations

from firmware_iface.feetech import FeetechChainEmulator, LineFaults
from hal.lab.feetech_arm import FeetechArm
from hal.registry import Robot, RobotSpec
from sim_backend.emulated_serial import open_bridged_robot
from sim_backend.options import Options
from sim_backend.world import SimWorld

__all__ = ["Options", "open_robot"]


def open_robot(spec: RobotSpec, options: Options) -> Robot:
    """A sim world whose arm is reached over Feetech's protocol on a pty; devices come back
    unconfigured."""
    chain = options.feetech

    def emulator(world: SimWorld) -> FeetechChainEmulator:
        return FeetechChainEmulator(
            chain.ids,
            clock=lambda: world.time,
            faults=LineFaults(drop_p=chain.drop_p, corrupt_p=chain.corrupt_p, seed=chain.fault_seed),
            encoder_offset_ticks=dict(zip(chain.ids, chain.encoder_offset_ticks)),
        )

    return open_bridged_robot(spec, options, emulator, FeetechArm, chain.arm_kwargs(), "feetech-emu")
