"""The `[sim]` section of pointing.toml: what only the simulated world needs to know.

One model for the section, whichever simulated backend reads it: `[sim.dynamixel]` sets up
the emulated servo chain of `serial-emu`, `[sim.feetech]` that of `feetech-emu`,
`[sim.cia402]` the emulated drives of `can-emu`, and each backend uses the sub-table that is
its own. So `config --defaults` can print the whole section and a file with every sub-table
is valid for every simulated backend.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator

from hal.config_schema import Strict, interval
from hal.lab.can_options import DriveOptions
from hal.lab.feetech_options import FeetechChainOptions
from hal.lab.serial_options import DynamixelChainOptions


class EmulatedLineOptions(Strict):
    """What every emulated serial chain (`[sim.dynamixel]`, `[sim.feetech]`) adds to its
    chain's options: a pty's timing and the seeded line faults."""

    timeout_s: float = Field(
        0.05, gt=0.0, le=5.0, description="wait for a status packet, s; a pty answers in well under 1 ms (ours)"
    )
    drop_p: float = Field(0.0, ge=0.0, le=0.5, description="share of status replies the chain drops (ours)")
    corrupt_p: float = Field(0.0, ge=0.0, le=0.5, description="share of replies with a broken checksum (ours)")
    fault_seed: int = Field(0, ge=0, lt=2**32, description="seed of the line faults (ours)")


class ChainEmulatorOptions(EmulatedLineOptions, DynamixelChainOptions):
    """`[sim.dynamixel]`: the emulated X-series chain of `serial-emu`, and its line faults."""

    models: tuple[str, str, str, str, str, str] = Field(
        ("XM430-W350",) * 6,
        description="the model of each emulated servo, per id, as the e-manual names it (XM430-W350, "
                    "XM430-W210, XH430-W350, XH430-W210, XM540-W270, XM540-W150, XL430-W250, XC430-W150, "
                    "XL330-M288); the arm reads each at ping, nothing else changes (ours)",
    )

    fast_sync_read: bool = Field(
        True, description="the servos' firmware has Fast Sync Read; false emulates older firmware, "
                          "which answers it with an instruction error, so the arm falls back to sync read (ours)"
    )
    encoder_offset_ticks: tuple[int, int, int, int, int, int] = Field(
        (0, 0, 0, 0, 0, 0),
        description="per id, ticks each encoder reads beyond the joint's true position (a horn "
                    "mounted off), until homing writes the servos' Homing Offset (ours)",
    )

    @field_validator("models")
    @classmethod
    def _models(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        from firmware_iface.dynamixel.models import by_name  # only when a chain names its models

        try:
            return tuple(by_name(name).name for name in v)
        except KeyError as exc:
            raise ValueError(exc.args[0]) from None

    @field_validator("encoder_offset_ticks")
    @classmethod
    def _encoder_offsets(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        # Homing must be able to cancel it: the Homing Offset register holds +-1,044,479, and
        # the zero offsets keep the joint's range inside 0..4095 on top of it.
        if any(not -1_040_000 <= t <= 1_040_000 for t in v):
            raise ValueError(f"encoder offsets must be ticks in -1040000..1040000, got {list(v)}")
        return v


class FeetechEmulatorOptions(EmulatedLineOptions, FeetechChainOptions):
    """`[sim.feetech]`: the emulated STS3215 chain of `feetech-emu`, and its line faults."""

    encoder_offset_ticks: tuple[int, int, int, int, int, int] = Field(
        (0, 0, 0, 0, 0, 0),
        description="per id, ticks each encoder reads beyond the joint's true position (a horn "
                    "mounted off), until homing writes the servos' homing offset (ours)",
    )

    @field_validator("encoder_offset_ticks")
    @classmethod
    def _encoder_offsets(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        # Homing must be able to cancel it: the STS homing offset holds -2047..2047.
        if any(not -2000 <= t <= 2000 for t in v):
            raise ValueError(f"encoder offsets must be ticks in -2000..2000, got {list(v)}")
        return v


class DriveEmulatorOptions(DriveOptions):
    """`[sim.cia402]`: the emulated CiA 402 drives of `can-emu`, and their faults."""

    sdo_timeout_s: float = Field(
        0.05, gt=0.0, le=5.0,
        description="wait for one SDO reply, s; the emulator answers in well under 1 ms (ours)"
    )
    sdo_drop_rate: float = Field(
        0.0, ge=0.0, le=0.5,
        description="share of SDO replies the drives drop (ours)"
    )
    sdo_delay_rate: float = Field(0.0, ge=0.0, le=0.5, description="share of SDO replies held back (ours)")
    fault_seed: int = Field(0, ge=0, lt=2**31, description="seed of the drives' fault injection (ours)")
    eds: Path | None = Field(
        None,
        description="the EDS/DCF the emulated drives serve and the client reads; unset = ours (ours)"
    )
    encoder_offset_counts: tuple[int, int, int, int, int, int] = Field(
        (0,) * 6,
        description="test: each drive reports its joint this many counts off, until homed (ours)"
    )


class Options(Strict):
    camera_height_m: float = Field(1.0, gt=0.2, le=10.0, description="overhead camera above the table, m (ours)")
    view_margin_m: float = Field(
        0.04, ge=0.0, le=1.0, description="table shown beyond the reachable sector and pointing targets, m (ours)"
    )
    fingertip_radius_m: float = Field(0.02, gt=0.0, le=0.1, description="orange fingertip ball, m (paper: a ball)")
    object_radius_m: float = Field(0.015, gt=0.0, le=0.1, description="pink object ball, m (paper: a ball)")
    physics_hz: int = Field(
        200, ge=60, le=2000,
        description="physics steps per simulated second; safety.control_period_s must be a whole number of "
                    "steps (200 Hz: 2 per 0.01 s; 240 Hz ran a 0.01 s period at 120 Hz) (ours)",
    )
    motor_force_n_m: float = Field(50.0, gt=0.0, description="position-motor force limit, N m (ours)")
    out_of_reach_m: tuple[float, float] = Field(
        (0.03, 0.09), description="out-of-reach objects lie this far beyond the straight arm's hand, m (ours)"
    )

    reaction_tolerance_deg: float | None = Field(
        1.5, gt=0.0, le=45.0,
        description="the scripted demonstrator reacts when the angle at the eye is within this: 1.5, a gesture that plainly points, while pointing success is judged at pointing.angle_tolerance_deg; unset or 3.0 = the first gesture the judge would pass (ours; docs/ARCHITECTURE.md, departure 7)",
    )

    fail_camera_at_tick: int | None = Field(
        None, ge=1, lt=2**31,
        description="drill: the camera fails (a DeviceFault, as when unplugged) from this tick of the run on, "
                    "in a session that started before it, so the run resumes past it; unset = never (ours)",
    )
    fail_arm_at_tick: int | None = Field(
        None, ge=1, lt=2**31,
        description="drill: the arm stops answering from this tick on, as fail_camera_at_tick (sim: a "
                    "DeviceFault; serial-emu: the servos stop replying; can-emu: the drives go bus-off); "
                    "unset = never (ours)",
    )

    dynamixel: ChainEmulatorOptions = ChainEmulatorOptions()
    feetech: FeetechEmulatorOptions = FeetechEmulatorOptions()
    cia402: DriveEmulatorOptions = DriveEmulatorOptions()

    @field_validator("out_of_reach_m")
    @classmethod
    def _band(cls, v: tuple[float, float]) -> tuple[float, float]:
        return interval(v, 0.0, 2.0, "m")
