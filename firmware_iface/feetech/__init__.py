"""Feetech STS serial servos (the STS3215 of the SO-100/SO-101 arms): packets, the memory
table, a serial client and an emulated chain."""

from firmware_iface.serial_bus.errors import (
    BusError,
    ChecksumError,
    HardwareAlert,
    PacketError,
    ReplySkipped,
    ResponseTimeout,
    TransientError,
)
from firmware_iface.serial_bus.faults import LineFaults

from .client import FeetechClient, PingResult
from .emulator import FeetechChainEmulator
from .memory_table import BAUD_RATES, MODELS, STS3215, STS3215_TABLE, ModelSpec

__all__ = [
    "BAUD_RATES",
    "MODELS",
    "STS3215",
    "STS3215_TABLE",
    "BusError",
    "ChecksumError",
    "FeetechChainEmulator",
    "FeetechClient",
    "HardwareAlert",
    "LineFaults",
    "ModelSpec",
    "PacketError",
    "PingResult",
    "ReplySkipped",
    "ResponseTimeout",
    "TransientError",
]
