"""FileCamera on a real video file and a real PNG sequence written by the test."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hal.clock import ManualClock
from hal.config_schema import ConfigError
from hal.errors import DeviceFault, LifecycleError
from hal.lab.file_camera import FileCamera
from hal.spec import CameraSpec

W, H, N = 320, 240, 30
SPEC = CameraSpec(width=W, height=H, max_frame_age=0.5)


def disc_x(i: int) -> int:
    return 40 + 8 * i


def draw(i: int) -> np.ndarray:
    image = np.full((H, W, 3), 40, np.uint8)
    cv2.circle(image, (disc_x(i), 120), 18, (0, 0, 255), -1)  # red in BGR
    return image


def centroid(image: np.ndarray) -> tuple[float, float]:
    b, g, r = (image[..., k].astype(int) for k in range(3))
    mask = (r > 150) & (g < 100) & (b < 100)
    assert mask.sum() > 200, "disc not found"
    ys, xs = np.nonzero(mask)
    return float(xs.mean()), float(ys.mean())


@pytest.fixture(scope="module")
def video(tmp_path_factory) -> str:
    path = str(tmp_path_factory.mktemp("video") / "disc.avi")
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (W, H))
    assert writer.isOpened()
    for i in range(N):
        writer.write(draw(i))
    writer.release()
    return path


@pytest.fixture(scope="module")
def pngs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("seq")
    for i in range(10):
        assert cv2.imwrite(str(folder / f"frame_{i:03d}.png"), draw(i))
    (folder / "notes.txt").write_text("not an image")
    return folder


def opened(cam: FileCamera) -> FileCamera:
    cam.configure()
    return cam


def test_video_frames_in_order_paced_by_file_fps(video):
    clock = ManualClock(100.0)
    cam = opened(FileCamera(SPEC, video, clock=clock))
    frames = [cam.read() for _ in range(N)]
    assert [f.sequence for f in frames] == list(range(1, N + 1))
    stamps = np.array([f.timestamp for f in frames])
    assert np.allclose(np.diff(stamps), 1 / 30.0)  # realtime pacing on the camera's clock
    assert stamps[0] == pytest.approx(100.0)
    for i, frame in enumerate(frames):
        assert frame.image.shape == (H, W, 3) and frame.image.dtype == np.uint8
        x, y = centroid(frame.image)
        assert x == pytest.approx(disc_x(i), abs=2.0)
        assert y == pytest.approx(120, abs=2.0)
    s = cam.settings()
    assert s["path"] == video and s["fps"] == pytest.approx(30.0)
    assert s["frame_count"] == N and s["size"] == [W, H] and s["kind"] == "video"
    cam.close()


def test_end_of_file_without_loop_is_a_device_fault(video):
    cam = opened(FileCamera(SPEC, video, realtime=False))
    for _ in range(N):
        cam.read()
    with pytest.raises(DeviceFault) as err:
        cam.read()
    assert err.value.device == f"file:{video}"
    assert f"end of recording after {N} frames" in str(err.value)
    with pytest.raises(DeviceFault):
        cam.read()
    cam.close()


def test_loop_starts_again_with_increasing_sequence_and_time(video):
    clock = ManualClock()
    cam = opened(FileCamera(SPEC, video, loop=True, clock=clock))
    frames = [cam.read() for _ in range(2 * N + 5)]
    assert [f.sequence for f in frames] == list(range(1, 2 * N + 6))
    assert all(b.timestamp > a.timestamp for a, b in zip(frames, frames[1:]))
    assert centroid(frames[N].image)[0] == pytest.approx(disc_x(0), abs=2.0)
    assert centroid(frames[2 * N + 4].image)[0] == pytest.approx(disc_x(4), abs=2.0)
    assert cam.settings()["passes"] == 2
    cam.close()


def test_read_latest_on_fresh_frame(video):
    clock = ManualClock()
    cam = opened(FileCamera(SPEC, video, clock=clock))
    frame = cam.read_latest(max_age=0.1)
    assert frame.sequence == 1
    cam.close()


@pytest.mark.parametrize("source", ["dir", "glob"])
def test_png_sequence_in_name_order(pngs, source):
    path = str(pngs) if source == "dir" else str(pngs / "frame_*.png")
    cam = opened(FileCamera(SPEC, path, realtime=False, fps=10.0))
    frames = [cam.read() for _ in range(10)]
    assert [f.sequence for f in frames] == list(range(1, 11))
    assert all(b.timestamp >= a.timestamp for a, b in zip(frames, frames[1:]))
    for i, frame in enumerate(frames):
        assert centroid(frame.image)[0] == pytest.approx(disc_x(i), abs=1.0)
    with pytest.raises(DeviceFault, match="end of recording after 10 frames"):
        cam.read()
    s = cam.settings()
    assert s["kind"] == "images" and s["frame_count"] == 10 and s["fps"] == 10.0
    cam.close()


def test_png_sequence_realtime_uses_given_fps(pngs):
    clock = ManualClock()
    cam = opened(FileCamera(SPEC, pngs, fps=10.0, clock=clock, loop=True))
    stamps = [cam.read().timestamp for _ in range(15)]
    assert np.allclose(np.diff(stamps), 0.1)
    cam.close()


def test_wrong_size_refused_naming_file_and_sizes(video):
    big = CameraSpec(width=640, height=480)
    cam = FileCamera(big, video)
    with pytest.raises(ConfigError) as err:
        cam.configure()
    text = str(err.value)
    assert video in text and "320 x 240" in text and "640 x 480" in text
    assert err.value.key == "size"


def test_wrong_size_resized_when_asked(video, pngs):
    big = CameraSpec(width=640, height=480)
    for source in (video, pngs):
        cam = opened(FileCamera(big, source, resize=True, realtime=False))
        frame = cam.read()
        assert frame.image.shape == (480, 640, 3)
        assert centroid(frame.image)[0] == pytest.approx(2 * disc_x(0), abs=3.0)
        assert cam.settings()["resized"] is True
        cam.close()


def test_missing_and_unreadable_files_refused(tmp_path):
    missing = str(tmp_path / "nope.avi")
    with pytest.raises(ConfigError, match="nope.avi: no such file"):
        FileCamera(SPEC, missing).configure()
    garbage = tmp_path / "garbage.avi"
    garbage.write_bytes(b"this is not a video" * 100)
    with pytest.raises(ConfigError) as err:
        FileCamera(SPEC, str(garbage)).configure()
    assert str(garbage) in str(err.value)
    bad_png = tmp_path / "bad.png"
    bad_png.write_bytes(b"not a png")
    with pytest.raises(ConfigError, match="bad.png"):
        FileCamera(SPEC, str(bad_png)).configure()
    with pytest.raises(ConfigError, match="no file matches"):
        FileCamera(SPEC, str(tmp_path / "*.jpg")).configure()


def test_read_before_configure_refused(video):
    with pytest.raises(LifecycleError):
        FileCamera(SPEC, video).read()


def test_identity_is_the_path(video):
    assert FileCamera(SPEC, video).identity() == {"camera": "file", "camera.path": video}
