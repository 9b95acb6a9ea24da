"""The `camera` table of a real backend's section: a USB camera or a recording, validated
at the edge like the rest of the config, and the one place that builds either."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from hal.camera import Camera
from hal.config_schema import Strict
from hal.spec import CameraSpec


class UsbCameraOptions(Strict):
    kind: Literal["usb"] = Field("usb", description="a USB camera through OpenCV (V4L2)")
    device: str = Field(
        "0", min_length=1, description="an index, or better a stable /dev/v4l/by-id/... path (ours)"
    )
    fourcc: str = Field("MJPG", min_length=4, max_length=4, description="pixel format asked of the device")
    fps: float = Field(30.0, gt=0.0, le=240.0, description="frame rate asked of the device, 1/s")
    exposure: float | None = Field(None, gt=0.0, description="manual exposure in the driver's units; none = keep")
    white_balance_k: float | None = Field(None, gt=1000.0, lt=15000.0, description="white balance, K; none = keep")
    read_timeout_s: float = Field(1.0, gt=0.0, le=30.0, description="no new frame for this long is a fault, s")


class FileCameraOptions(Strict):
    kind: Literal["file"] = Field("file", description="a recording: frames from a video or image files")
    path: str = Field(min_length=1, description="a video file, a directory of images, or a glob")
    loop: bool = Field(False, description="start again at the end instead of failing")
    realtime: bool = Field(True, description="pace frames at the recording's rate")
    resize: bool = Field(False, description="resize frames of another size instead of refusing them")


CameraOptions = Annotated[UsbCameraOptions | FileCameraOptions, Field(discriminator="kind")]


def open_camera(spec: CameraSpec, options: UsbCameraOptions | FileCameraOptions) -> Camera:
    if isinstance(options, FileCameraOptions):
        from hal.lab.file_camera import FileCamera

        return FileCamera(spec, options.path, loop=options.loop, realtime=options.realtime, resize=options.resize)
    from hal.lab.usb_camera import UsbCamera

    return UsbCamera(spec, options.device, fourcc=options.fourcc, fps=options.fps, exposure=options.exposure,
                     white_balance=options.white_balance_k, read_timeout=options.read_timeout_s)
