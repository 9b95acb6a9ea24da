"""Registry entry of the `serial` backend: the arm on a Dynamixel Protocol 2.0 chain.

    [serial]
    port = "/dev/serial/by-id/usb-FTDI_USB__-__Serial_Converter_FT4TFSV1-if00-port0"
    baudrate = 1000000
    ids = [1, 2, 3, 4, 5, 6]              # J1, J2, then the four held joints
    zero_offset_ticks = [1024, 683, 2048, 2048, 2048, 2048]
    direction = [1, 1, 1, 1, 1, 1]
    [serial.camera]
    kind = "usb"                          # or "file" to replay a recording
    device = "/dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920-video-index0"

`open_robot` gives the lab's robot: this arm, the camera over the table and the person at the
keyboard as the demonstrator.
"""

from __future__ import annotations

from hal.config_schema import ConfigError
from hal.lab.dynamixel_arm import DynamixelArm
from hal.lab.robot import lab_robot
from hal.lab.serial_options import Options
from hal.registry import Robot, RobotSpec
from hal.safety import SafeArm

__all__ = ["Options", "open_arm", "open_robot"]


def open_arm(spec: RobotSpec, options: Options) -> SafeArm:
    """The Dynamixel arm behind its safety layer, unconfigured; a wall-clock watchdog thread runs."""
    for key, why in options.unset_required().items():
        raise ConfigError("serial", key, why)
    assert options.port is not None
    arm = DynamixelArm(spec.arm, options.port, baudrate=options.baudrate, **options.arm_kwargs())
    return SafeArm(arm, spec.safety, watchdog_thread=True)


def open_robot(spec: RobotSpec, options: Options) -> Robot:
    """The lab's robot: the Dynamixel arm, the USB camera (or a recording) and the person at
    the keyboard as the demonstrator. Devices come back unconfigured."""
    return lab_robot(spec, open_arm(spec, options), options.camera)
