"""`Camera` owns read() and read_latest(); a synchronous camera and a camera with a reader
thread both fill in its template, and neither overrides the reads."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from hal.camera import Camera
from hal.clock import ManualClock
from hal.errors import DeviceFault, LifecycleError
from hal.lab.file_camera import FileCamera
from hal.lab.usb_camera import UsbCamera
from hal.spec import CameraSpec
from hal.types import Frame
from sim_backend.camera import SimCamera

SPEC = CameraSpec(8, 6, max_frame_age=0.5)


class CountingCamera(Camera):
    """Synchronous: every grab is a capture, stamped with the capture's count."""

    def __init__(self, clock: ManualClock) -> None:
        super().__init__(SPEC, clock, name="sync")
        self.grabs = 0

    def _grab(self) -> tuple[np.ndarray, float]:
        self.grabs += 1
        return np.full((SPEC.height, SPEC.width, 3), self.grabs, np.uint8), self.clock.now()


class ThreadedCamera(Camera):
    """A reader thread's camera, reduced to the template: `capture()` is one reader step."""

    def __init__(self, clock: ManualClock) -> None:
        super().__init__(SPEC, clock, name="threaded")
        self.grabs = 0
        self._cond = threading.Condition()
        self._newest: Frame | None = None

    def _grab(self) -> tuple[np.ndarray, float]:
        self.grabs += 1
        return np.full((SPEC.height, SPEC.width, 3), self.grabs, np.uint8), self.clock.now()

    def capture(self) -> None:
        frame = self._number(*self._grab())
        with self._cond:
            self._newest = frame
            self._cond.notify_all()

    def _next_frame(self, after: int) -> Frame:
        with self._cond:
            if not self._cond.wait_for(lambda: self._newest is not None and self._newest.sequence > after, 0.2):
                raise DeviceFault(self.device_name, "no new frame")
            assert self._newest is not None
            return self._newest

    def _latest(self) -> Frame | None:
        with self._cond:
            return self._newest


def test_a_synchronous_camera_grabs_on_every_read():
    camera = CountingCamera(ManualClock(3.0))
    with pytest.raises(LifecycleError):
        camera.read()
    camera.configure()
    frames = [camera.read(), camera.read(), camera.read_latest()]
    assert camera.grabs == 3 and [f.sequence for f in frames] == [1, 2, 3]
    assert [int(f.image[0, 0, 0]) for f in frames] == [1, 2, 3]
    assert all(f.timestamp == 3.0 for f in frames)


def test_a_reader_thread_camera_reads_new_frames_and_the_latest_without_waiting():
    camera = ThreadedCamera(ManualClock(1.0))
    camera.configure()
    camera.capture()
    camera.capture()
    latest = camera.read_latest()
    assert latest.sequence == 2 and camera.grabs == 2  # the newest, and no capture for it
    assert camera.read_latest().sequence == 2  # the same frame again, not a new one
    with pytest.raises(DeviceFault, match="no new frame"):
        camera.read()  # read() never hands out a frame already delivered
    timer = threading.Timer(0.02, camera.capture)
    timer.start()
    assert camera.read().sequence == 3  # waited for the reader's next one
    timer.join()


@pytest.mark.parametrize("backend", [UsbCamera, FileCamera, SimCamera])
def test_no_backend_overrides_the_reads(backend):
    assert "read" not in vars(backend) and "read_latest" not in vars(backend)
    assert backend._grab is not Camera._grab
