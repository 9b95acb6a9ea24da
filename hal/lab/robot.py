"""The lab's robot from a real arm backend: its arm, the camera over the table, and the person
at the keyboard as the demonstrator. Shared by the `serial` and `can` backends."""

from __future__ import annotations

from hal.lab.camera_options import FileCameraOptions, UsbCameraOptions, open_camera
from hal.lab.keyboard_demonstrator import KeyboardDemonstrator
from hal.registry import Robot, RobotSpec
from hal.safety import SafeArm


def lab_robot(spec: RobotSpec, arm: SafeArm,
              camera: UsbCameraOptions | FileCameraOptions) -> Robot:
    """Devices come back unconfigured; the arm is closed again if the camera cannot be built."""
    try:
        opened = open_camera(spec.camera, camera)
    except BaseException:
        arm.close()
        raise
    return Robot(arm=arm, camera=opened, demonstrator=KeyboardDemonstrator(spec=spec.person))
