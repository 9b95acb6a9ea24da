"""Registry entry of the `can` backend: the arm on six CiA 402 drives over CANopen.

    [can]
    interface = "socketcan"          # python-can interface; leave out to use python-can's own
    channel = "can0"                 #   config file / CAN_INTERFACE, CAN_CHANNEL, CAN_BITRATE
    bitrate = 1000000
    node_ids = [1, 2, 3, 4, 5, 6]    # J1, J2, then the four held joints
    counts_per_rev = [4096, 4096, 4096, 4096, 4096, 4096]
    gear_ratio = [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
    direction = [1, 1, 1, 1, 1, 1]
    zero_offset_counts = [0, 0, 0, 0, 0, 0]
    eds = "drives/servo.eds"         # the drives' EDS/DCF; or a list, one per node id in order,
                                     #   or a table { "1" = "a.eds", ... }; ours when left out
    [can.camera]
    kind = "usb"                     # or "file" to replay a recording
    device = "/dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920-video-index0"

`open_robot` gives the lab's robot: this arm, the camera over the table and the person at the
keyboard as the demonstrator.
"""

from __future__ import annotations

from hal.lab.can_options import Options
from hal.lab.cia402_arm import Cia402Arm
from hal.lab.robot import lab_robot
from hal.registry import Robot, RobotSpec
from hal.safety import SafeArm

__all__ = ["Options", "open_arm", "open_robot"]


def open_arm(spec: RobotSpec, options: Options) -> SafeArm:
    """The CiA 402 arm behind its safety layer, unconfigured; a wall-clock watchdog thread runs."""
    arm = Cia402Arm(spec.arm, interface=options.interface, channel=options.channel,
                    bitrate=options.bitrate, **options.arm_kwargs())
    return SafeArm(arm, spec.safety, watchdog_thread=True)


def open_robot(spec: RobotSpec, options: Options) -> Robot:
    """The lab's robot: the CiA 402 arm, the USB camera (or a recording) and the person at the
    keyboard as the demonstrator. Devices come back unconfigured."""
    return lab_robot(spec, open_arm(spec, options), options.camera)
