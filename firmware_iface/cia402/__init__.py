"""CiA 402 servo drives over CANopen: object dictionary, state machine tables, drive
emulator and host client. Imports nothing of ours outside this package."""

from .client import Cia402Client, JointSpec, default_joints
from .clock import WallClock
from .emulator import Cia402Emulator, EmulatedDrive
from .errors import (
                     Cia402CommandError,
                     Cia402ConfigError,
                     Cia402DictionaryError,
                     Cia402EmcyError,
                     Cia402Error,
                     Cia402FaultError,
                     Cia402FrameError,
                     Cia402HeartbeatError,
                     Cia402LimitError,
                     Cia402SdoError,
                     Cia402SdoTimeoutError,
                     Cia402StateError,
                     Cia402TimeoutError,
)
from .faults import DriveFaults
from .od import eds_text, write_eds
from .statemachine import State
from .units import JointScaling

__all__ = [
    "Cia402Client", "Cia402CommandError", "Cia402ConfigError", "Cia402DictionaryError", "Cia402EmcyError",
    "Cia402Emulator", "Cia402Error", "Cia402FaultError", "Cia402FrameError",
    "Cia402HeartbeatError", "Cia402LimitError", "Cia402SdoError", "Cia402SdoTimeoutError",
    "Cia402StateError", "Cia402TimeoutError", "DriveFaults", "EmulatedDrive", "JointScaling",
    "JointSpec", "State", "WallClock", "default_joints", "eds_text", "write_eds",
]
