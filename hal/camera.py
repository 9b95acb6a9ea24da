"""The camera interface: `read()` for the next frame, `read_latest(max_age)` for a fresh one."""

from __future__ import annotations

from abc import ABC, abstractmethod

from hal.clock import Clock, WallClock
from hal.errors import StaleFrameError
from hal.lifecycle import Lifecycle, LifecycleState
from hal.spec import CameraSpec
from hal.types import Frame


class Camera(Lifecycle, ABC):
    """A colour camera. Frames are BGR uint8 arrays of the spec's size."""

    def __init__(self, spec: CameraSpec, clock: Clock | None = None, name: str = "camera") -> None:
        super().__init__()
        self.spec = spec
        self.clock: Clock = clock or WallClock()
        self.device_name = name
        self._sequence = 0

    @abstractmethod
    def _grab(self) -> tuple[object, float]:
        """Capture one image now: (BGR array, timestamp on this camera's clock)."""

    def _latest(self) -> Frame | None:
        """The newest frame already captured, if the backend keeps one (reader threads do)."""
        return None

    def identity(self) -> dict[str, str]:
        """What names this very camera (a stable path, a serial number), for calibrations."""
        return {"camera": self.device_name}

    def settings(self) -> dict[str, object]:
        """What the device really set (exposure, white balance...), read back."""
        return {}

    def read(self) -> Frame:
        self.require(LifecycleState.INACTIVE, LifecycleState.ACTIVE, action="read a frame")
        image, stamp = self._grab()
        self._sequence += 1
        return Frame(image, stamp, self._sequence)  # type: ignore[arg-type]

    def read_latest(self, max_age: float | None = None) -> Frame:
        """The newest frame, refused when older than `max_age` seconds."""
        max_age = self.spec.max_frame_age if max_age is None else max_age
        frame = self._latest()
        if frame is None:
            frame = self.read()
        age = self.clock.now() - frame.timestamp
        if age > max_age:
            raise StaleFrameError(
                self.device_name,
                f"newest frame #{frame.sequence} is {age:.3f} s old (allowed {max_age:.3f} s)",
            )
        return frame
