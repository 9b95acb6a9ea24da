"""The `[feetech]` section's schema: what the host must know about the lab's Feetech STS chain.

Apart from the backend (`hal.lab.feetech_robot`) so that reading a config never loads the
Feetech code; the emulated chain of `[sim.feetech]` shares `FeetechChainOptions`. The keys
are the `[serial]` section's (a chain of six servos on one port, as docs/feetech.md shows);
what differs is the ids Feetech allows (0..253) and its baud rates.
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field, field_validator

from hal.config_schema import bus_ids
from hal.lab.serial_options import ChainOptions, LabChainOptions

__all__ = ["BAUD_RATES", "FeetechChainOptions", "Options"]

# The Baud Rate field's rates (indices 0..7) in Feetech's memory table and SDK; kept here as
# numbers so that reading a config loads no device code (a test holds them to the table).
BAUD_RATES = (1_000_000, 500_000, 250_000, 128_000, 115_200, 76_800, 57_600, 38_400)


class FeetechChainOptions(ChainOptions):
    """The chain's ids, calibration and protocol timing, with Feetech's id range."""

    @field_validator("ids")
    @classmethod
    def _ids(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        return bus_ids(v, 0, 253, "servo ids")


class Options(FeetechChainOptions, LabChainOptions):
    section: ClassVar[str] = "feetech"

    port: str | None = Field(
        None,
        min_length=1,
        description="required for the feetech backend, no default: any pyserial URL, best the adapter's "
                    "stable /dev/serial/by-id/... path (`pointing devices` lists them) (ours)",
    )
    baudrate: int = Field(
        1_000_000, description="line rate, baud: the servos' Baud Rate field (STS3215 factory setting 1000000)"
    )

    @field_validator("baudrate")
    @classmethod
    def _baud(cls, v: int) -> int:
        if v not in BAUD_RATES:
            rates = ", ".join(str(b) for b in BAUD_RATES)
            raise ValueError(f"{v} is not a Feetech STS rate ({rates})")
        return v
