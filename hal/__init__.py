"""Hardware abstraction layer: what the learner sees of the arm, the camera and the demonstrator.

Everything here is in SI units: joint angles in radians, lengths in metres, times in
seconds. (The `pointing` package's public API speaks degrees, as a type of its own:
`pointing.open_robot` opens a backend through `hal.open_robot` and converts at its edge.)

    from hal import BACKENDS, open_robot          # backends by name, python-can style
    robot = open_robot("sim", spec, options)      # a RobotSpec and the backend's options model

The names below are loaded when first asked for (PEP 562), so that importing one small
module of the HAL (its errors, for a command line's error boundary) does not import numpy
and every interface with it.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOMES: dict[str, str] = {
    "Arm": "hal.arm", "ArmInterface": "hal.arm", "Camera": "hal.camera", "Demonstrator": "hal.demonstrator",
    "Placement": "hal.demonstrator", "DeviceFault": "hal.errors", "EStopLatchedError": "hal.errors",
    "HalError": "hal.errors", "HeldJointError": "hal.errors", "LifecycleError": "hal.errors",
    "MoveTimeoutError": "hal.errors", "NotEnabledError": "hal.errors", "StaleFrameError": "hal.errors",
    "UnsafeCommandError": "hal.errors", "WatchdogError": "hal.errors", "LifecycleState": "hal.lifecycle",
    "MoveResult": "hal.safety", "SafeArm": "hal.safety", "ArmSpec": "hal.spec", "CameraSpec": "hal.spec",
    "JointLimits": "hal.spec", "SafetySpec": "hal.spec", "CommandResult": "hal.types", "Frame": "hal.types",
    "JointState": "hal.types", "BACKENDS": "hal.registry", "BackendDescriptor": "hal.registry",
    "Robot": "hal.registry", "RobotSpec": "hal.registry", "open_robot": "hal.registry",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'hal' has no attribute {name!r}")
    return getattr(importlib.import_module(home), name)
