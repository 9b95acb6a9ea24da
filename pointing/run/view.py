"""The camera's latest frame as a file a person can keep open: their view of the table in a
rehearsal, where there is no table to look at, and a second view on the lab's arm."""

from __future__ import annotations

import os
from pathlib import Path

import cv2

from hal.config_schema import ConfigError
from hal.types import Frame
from pointing.run.directory import deleted

QUALITY = 80  # JPEG quality: a view to look at, not data


class ViewFile:
    """Writes each frame it is handed to `path` as JPEG, replacing the previous one whole (a
    temporary file renamed over it), so a viewer never reads half a frame. Not fsynced: a frame
    lost in a crash is replaced by the next one."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._temporary = self.path.with_name(f".{self.path.name}.tmp")

    def __call__(self, frame: Frame) -> None:
        ok, encoded = cv2.imencode(".jpg", frame.image, [cv2.IMWRITE_JPEG_QUALITY, QUALITY])
        if not ok:
            return  # a frame OpenCV cannot encode is not shown; the next one will be
        try:
            self._temporary.write_bytes(encoded.tobytes())
            os.replace(self._temporary, self.path)
        except OSError as exc:
            if not self.path.parent.is_dir():
                raise deleted(self.path.parent) from None
            raise ConfigError(str(self.path), "", f"cannot write the camera's view: {exc.strerror or exc}") from None
