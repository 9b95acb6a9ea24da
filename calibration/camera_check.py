"""The camera check: one frame saved, and what the device really set, read back."""

from __future__ import annotations

from calibration.context import Context
from calibration.schema import CameraCal
from hal.files import atomic_write_png


def run(ctx: Context) -> dict[str, CameraCal]:
    frame = ctx.frame()
    height, width = frame.image.shape[:2]
    path = atomic_write_png(ctx.previews / "camera.png", frame.image)
    settings = {k: str(v) for k, v in ctx.robot.camera.settings().items()}
    ctx.answers.table(f"camera {ctx.robot.camera.device_name}", [
        ("frame", f"{width} x {height}, saved to {path}"),
        *((k, v) for k, v in sorted(settings.items())),
        *((k, v) for k, v in sorted(ctx.robot.camera.identity().items())),
    ])
    if (width, height) != (ctx.robot.camera.spec.width, ctx.robot.camera.spec.height):
        raise ValueError(f"camera: frames are {width} x {height}, the config asks for "
                         f"{ctx.robot.camera.spec.width} x {ctx.robot.camera.spec.height}")
    if not ctx.answers.confirm(f"Does {path} show the whole table, sharp and evenly lit?", default=True):
        raise ValueError("camera: not accepted; fix the camera and re-run the step")
    return {"camera": CameraCal(width_px=width, height_px=height, settings=settings, frame_png=path.name)}
