"""Hardware abstraction layer: what the learner sees of the arm, the camera and the demonstrator."""

from hal.arm import Arm, ArmInterface
from hal.camera import Camera
from hal.demonstrator import Demonstrator, Placement
from hal.errors import (
    DeviceFault,
    EStopLatchedError,
    HalError,
    HeldJointError,
    LifecycleError,
    MoveTimeoutError,
    NotEnabledError,
    StaleFrameError,
    UnsafeCommandError,
    WatchdogError,
)
from hal.lifecycle import LifecycleState
from hal.safety import MoveResult, SafeArm
from hal.spec import ArmSpec, CameraSpec, JointLimits, SafetySpec
from hal.types import CommandResult, Frame, JointState

__all__ = [
    "Arm", "ArmInterface", "ArmSpec", "Camera", "CameraSpec", "CommandResult", "Demonstrator", "DeviceFault",
    "EStopLatchedError", "Frame", "HalError", "HeldJointError", "JointLimits", "JointState",
    "LifecycleError", "LifecycleState", "MoveResult", "MoveTimeoutError", "NotEnabledError", "Placement",
    "SafeArm", "SafetySpec", "StaleFrameError", "UnsafeCommandError", "WatchdogError",
]
