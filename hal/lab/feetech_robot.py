"""Registry entry of the `feetech` backend: the arm on a Feetech STS3215 chain.

    [feetech]
    port = "/dev/serial/by-id/usb-1a86_USB_Single_Serial_5A46083062-if00"
    baudrate = 1000000
    ids = [1, 2, 3, 4, 5, 6]              # J1, J2, then the four held joints
    zero_offset_ticks = [1024, 683, 2048, 2048, 2048, 2048]
    direction = [1, 1, 1, 1, 1, 1]
    [feetech.camera]
    kind = "usb"
    device = "/dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920-video-index0"

`open_robot` gives the lab's robot: this arm, the camera over the table and the person at the
keyboard as the demonstrator (docs/feetech.md: wiring, ids, baud rate, first power-up).
"""

from __future__ import annotations

from hal.config_schema import ConfigError
from hal.lab.feetech_arm import FeetechArm
from hal.lab.feetech_options import Options
from hal.lab.robot import lab_robot
from hal.registry import Robot, RobotSpec
from hal.safety import SafeArm

__all__ = ["Options", "open_arm", "open_robot"]


def open_arm(spec: RobotSpec, options: Options) -> SafeArm:
    """The Feetech arm behind its safety layer, unconfigured; a wall-clock watchdog thread runs.

    Raises:
        ConfigError: the port is not set.
    """
    for key, why in options.unset_required().items():
        raise ConfigError("feetech", key, why)
    assert options.port is not None
    arm = FeetechArm(spec.arm, options.port, baudrate=options.baudrate, **options.arm_kwargs())
    return SafeArm(arm, spec.safety, watchdog_thread=True)


def open_robot(spec: RobotSpec, options: Options) -> Robot:
    """The lab's robot: the Feetech arm, the USB camera (or a recording) and the person at the
    keyboard. Devices come back unconfigured."""
    return lab_robot(spec, open_arm(spec, options), options.camera)
