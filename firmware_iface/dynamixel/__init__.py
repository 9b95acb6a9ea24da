"""Dynamixel Protocol 2.0: packets, the X-series control table, a serial client and an emulator."""

from .client import ClientStats, DynamixelClient, PingResult
from .control_table import X_SERIES_TABLE
from .emulator import DynamixelChainEmulator
from .errors import (
    ChecksumError,
    DynamixelError,
    HardwareAlert,
    PacketError,
    ReplySkipped,
    ResponseTimeout,
    StatusError,
    TransientError,
)
from .faults import LineFaults
from .models import MODELS, XM430_W350, ModelSpec, radians_to_ticks, ticks_to_radians

__all__ = [
    "MODELS",
    "XM430_W350",
    "X_SERIES_TABLE",
    "ChecksumError",
    "ClientStats",
    "DynamixelChainEmulator",
    "DynamixelClient",
    "DynamixelError",
    "HardwareAlert",
    "LineFaults",
    "ModelSpec",
    "PacketError",
    "PingResult",
    "ReplySkipped",
    "ResponseTimeout",
    "StatusError",
    "TransientError",
    "radians_to_ticks",
    "ticks_to_radians",
]
