"""`file`: a camera that plays a video file or an image sequence.

For tests, and for replaying a recorded session through the same code as a live camera.
The source is a video file (anything OpenCV's VideoCapture decodes), a directory of
PNG/JPG/BMP images taken in name order, a glob (``frames/*.png``) or one image. Playback is
paced by the file's frame rate on the camera's clock (``realtime=True``; a `ManualClock`
makes it deterministic) or runs as fast as frames are asked for (``realtime=False``).

Frames must have the size of the `CameraSpec`; a file of another size is refused when the
camera is configured unless ``resize=True``. A missing or unreadable file is a
`ConfigError` naming it. The end of the recording without ``loop`` is a `DeviceFault`,
the same thing a live camera that stops delivering reports.
"""

from __future__ import annotations

import glob as globmod
import math
import os
from pathlib import Path

import cv2
import numpy as np

from hal.camera import Camera
from hal.clock import Clock
from hal.config_schema import ConfigError
from hal.errors import DeviceFault
from hal.spec import CameraSpec

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")
DEFAULT_FPS = 30.0


class FileCamera(Camera):
    """Plays `path` (video file, image directory, glob or single image) as a camera."""

    def __init__(
        self,
        spec: CameraSpec,
        path: str | os.PathLike[str],
        *,
        loop: bool = False,
        realtime: bool = True,
        resize: bool = False,
        fps: float | None = None,
        clock: Clock | None = None,
        name: str | None = None,
    ) -> None:
        self.path = str(path)
        super().__init__(spec, clock, name or f"file:{self.path}")
        if fps is not None and not (math.isfinite(fps) and fps > 0):
            raise ConfigError(self.path, "fps", f"must be a positive number, got {fps}")
        self.loop = loop
        self.realtime = realtime
        self.resize = resize
        self._fps_override = fps
        self.fps = fps or DEFAULT_FPS
        self._kind = ""  # "video" or "images"
        self._images: list[str] = []
        self._cap: cv2.VideoCapture | None = None
        self._frame_count = 0
        self._source_size: tuple[int, int] | None = None
        self._index = 0  # frames delivered in the current pass
        self._delivered = 0  # frames delivered in all passes
        self._passes = 0
        self._t0: float | None = None
        self._ended = False

    def identity(self) -> dict[str, str]:
        """The recording, by its path as configured."""
        return {"camera": "file", "camera.path": self.path}

    # ------------------------------------------------------------------ opening

    def _resolve(self) -> None:
        path = self.path
        if any(ch in path for ch in "*?["):
            files = sorted(f for f in globmod.glob(path) if os.path.isfile(f))
            if not files:
                raise ConfigError(path, "", "no file matches this pattern")
            self._kind, self._images = "images", files
        elif os.path.isdir(path):
            files = sorted(
                str(p) for p in Path(path).iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
            )
            if not files:
                raise ConfigError(path, "", f"directory holds no images ({', '.join(IMAGE_SUFFIXES)})")
            self._kind, self._images = "images", files
        elif os.path.isfile(path):
            if Path(path).suffix.lower() in IMAGE_SUFFIXES:
                self._kind, self._images = "images", [path]
            else:
                self._kind = "video"
        else:
            raise ConfigError(path, "", "no such file or directory")
        if not os.access(path if self._kind == "video" else self._images[0], os.R_OK):
            raise ConfigError(path, "", "file is not readable (permission denied)")

    def _open_video(self) -> cv2.VideoCapture:
        cap = cv2.VideoCapture(self.path)
        if not cap.isOpened():
            cap.release()
            raise ConfigError(self.path, "", "cannot be read as a video (OpenCV could not open or decode it)")
        return cap

    def _on_configure(self) -> None:
        self._resolve()
        if self._kind == "video":
            cap = self._open_video()
            file_fps = cap.get(cv2.CAP_PROP_FPS)
            if self._fps_override is None and math.isfinite(file_fps) and file_fps > 0:
                self.fps = float(file_fps)
            count = cap.get(cv2.CAP_PROP_FRAME_COUNT)
            self._frame_count = int(count) if math.isfinite(count) and count > 0 else 0
            ok, first = cap.read()
            cap.release()
            if not ok or first is None:
                raise ConfigError(self.path, "", "cannot be read as a video (no frame could be decoded)")
        else:
            self._frame_count = len(self._images)
            first = self._imread(self._images[0])
        self._source_size = (int(first.shape[1]), int(first.shape[0]))
        self._check_size(first, self.path)
        self._rewind()
        self._delivered = 0
        self._passes = 0
        self._t0 = None
        self._ended = False

    def _imread(self, file: str) -> np.ndarray:
        image = cv2.imread(file, cv2.IMREAD_COLOR)
        if image is None:
            raise ConfigError(file, "", "cannot be read as an image")
        return image

    def _check_size(self, image: np.ndarray, where: str) -> None:
        h, w = image.shape[:2]
        if (w, h) != (self.spec.width, self.spec.height) and not self.resize:
            raise ConfigError(
                where,
                "size",
                f"frames are {w} x {h} px but the camera spec expects "
                f"{self.spec.width} x {self.spec.height} px (pass resize=True to scale them)",
            )

    def _rewind(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None
        if self._kind == "video":
            self._cap = self._open_video()
        self._index = 0

    # ------------------------------------------------------------------ frames
    def _next_image(self) -> np.ndarray | None:
        if self._kind == "video":
            assert self._cap is not None
            ok, image = self._cap.read()
            return image if ok and image is not None else None
        if self._index >= len(self._images):
            return None
        return self._imread(self._images[self._index])

    def _grab(self) -> tuple[np.ndarray, float]:
        if self._ended:
            raise DeviceFault(self.device_name, f"end of recording after {self._index} frames")
        image = self._next_image()
        if image is None and self.loop and self._index > 0:
            self._passes += 1
            self._rewind()
            image = self._next_image()
        if image is None:
            self._ended = True
            raise DeviceFault(self.device_name, f"end of recording after {self._index} frames")
        where = self._images[self._index] if self._kind == "images" else self.path
        self._check_size(image, where)
        if image.shape[:2] != (self.spec.height, self.spec.width):
            image = cv2.resize(image, (self.spec.width, self.spec.height), interpolation=cv2.INTER_AREA)
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise DeviceFault(self.device_name,
                              f"frame {self._index} is not a BGR uint8 image: {image.shape} {image.dtype}")
        if self.realtime:
            if self._t0 is None:
                self._t0 = self.clock.now()
            due = self._t0 + self._delivered / self.fps
            wait = due - self.clock.now()
            if wait > 0:
                self.clock.sleep(wait)
        stamp = self.clock.now()
        self._index += 1
        self._delivered += 1
        return np.ascontiguousarray(image), stamp

    def settings(self) -> dict[str, object]:
        return {
            "backend": "file",
            "path": self.path,
            "kind": self._kind,
            "fps": self.fps,
            "frame_count": self._frame_count,
            "size": [self.spec.width, self.spec.height],
            "source_size": list(self._source_size) if self._source_size else None,
            "resized": bool(self._source_size and self._source_size != (self.spec.width, self.spec.height)),
            "loop": self.loop,
            "realtime": self.realtime,
            "position": self._index,
            "passes": self._passes,
        }

    def _on_close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None
