"""Discovery against a kernel tree built in a folder the way Linux lays it out: udev's
relative by-id links, the usb-serial bus whose entries link into the device tree, the FTDI
driver's latency_timer attribute ("16\\n"), the video4linux class with name/index/device."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from hal.lab import discovery
from hal.lab.discovery import CameraFormat, Roots

FTDI_BY_ID = "usb-FTDI_USB__-__Serial_Converter_FT4TFSV1-if00-port0"
CAM_BY_ID = "usb-046d_HD_Pro_Webcam_C920_ABC123-video-index0"

# As `v4l2-ctl -d /dev/video0 --list-formats-ext` prints it (v4l-utils 1.22).
V4L2_OUTPUT = """\
ioctl: VIDIOC_ENUM_FMT
\tType: Video Capture

\t[0]: 'YUYV' (YUYV 4:2:2)
\t\tSize: Discrete 640x480
\t\t\tInterval: Discrete 0.033s (30.000 fps)
\t\t\tInterval: Discrete 0.067s (15.000 fps)
\t\tSize: Discrete 1920x1080
\t\t\tInterval: Discrete 0.200s (5.000 fps)
\t[1]: 'MJPG' (Motion-JPEG, compressed)
\t\tSize: Discrete 640x480
\t\t\tInterval: Discrete 0.033s (30.000 fps)
\t\tSize: Discrete 1920x1080
\t\t\tInterval: Discrete 0.033s (30.000 fps)
"""


def _ftdi_tree(root: Path, latency: str | None = "16\n") -> Roots:
    """/dev/ttyUSB0 with its by-id link, and its sysfs entry with the latency timer."""
    dev, sys_ = root / "dev", root / "sys"
    (dev / "serial" / "by-id").mkdir(parents=True)
    (dev / "ttyUSB0").write_text("")
    (dev / "serial" / "by-id" / FTDI_BY_ID).symlink_to("../../ttyUSB0")  # udev's links are relative
    usb = sys_ / "devices" / "pci0000:00" / "0000:00:14.0" / "usb1" / "1-2"
    port = usb / "1-2:1.0" / "ttyUSB0"
    port.mkdir(parents=True)
    for name, value in (("idVendor", "0403"), ("idProduct", "6014"), ("serial", "FT4TFSV1")):
        (usb / name).write_text(value + "\n")
    if latency is not None:
        (port / "latency_timer").write_text(latency)
    bus = sys_ / "bus" / "usb-serial" / "devices"
    bus.mkdir(parents=True)
    (bus / "ttyUSB0").symlink_to("../../../devices/pci0000:00/0000:00:14.0/usb1/1-2/1-2:1.0/ttyUSB0")
    return Roots(dev=dev, sys=sys_)


def _comports(*devices: str):
    def listed():
        return [SimpleNamespace(device=d, vid=0x0403, pid=0x6014, manufacturer="FTDI",
                                product="USB <-> Serial Converter", serial_number="FT4TFSV1",
                                description="USB <-> Serial Converter") for d in devices]
    return listed


def test_an_ftdi_port_with_its_stable_name_usb_ids_and_latency_timer(tmp_path):
    roots = _ftdi_tree(tmp_path)
    [port] = discovery.serial_ports(roots, comports=_comports("/dev/ttyUSB0"))
    assert port.device == "/dev/ttyUSB0"
    assert port.by_id == (str(roots.dev / "serial" / "by-id" / FTDI_BY_ID),)
    assert port.usb_id == "0403:6014" and port.serial_number == "FT4TFSV1" and port.manufacturer == "FTDI"
    assert port.latency_timer_ms == 16


def test_the_latency_timer_is_found_through_the_by_id_name_too(tmp_path):
    roots = _ftdi_tree(tmp_path, latency="1\n")
    assert discovery.latency_timer_ms(roots.dev / "serial" / "by-id" / FTDI_BY_ID, roots) == 1
    assert discovery.latency_timer_ms(roots.dev / "ttyUSB0", roots) == 1


def test_a_port_without_the_ftdi_attribute_has_no_latency_timer(tmp_path):
    roots = _ftdi_tree(tmp_path, latency=None)
    assert discovery.latency_timer_ms(roots.dev / "ttyUSB0", roots) is None
    assert discovery.latency_timer_ms("/dev/pts/7", roots) is None  # a pty: no usb-serial entry
    assert discovery.latency_timer_ms("socket://localhost:4000", roots) is None


def test_a_port_without_udev_links_has_no_stable_name(tmp_path):
    roots = _ftdi_tree(tmp_path)
    (roots.dev / "ttyUSB1").write_text("")
    ports = discovery.serial_ports(roots, comports=_comports("/dev/ttyUSB1", "/dev/ttyUSB0"))
    assert [p.device for p in ports] == ["/dev/ttyUSB0", "/dev/ttyUSB1"]
    assert ports[1].by_id == () and ports[1].latency_timer_ms is None


def test_whatever_this_machine_has_is_listed_without_failing():
    ports = discovery.serial_ports()
    assert all(p.device.startswith("/dev/") for p in ports)
    assert isinstance(discovery.cameras(), list)


def _camera_tree(root: Path) -> Roots:
    """A UVC camera: video0 captures, video1 is its metadata node, both under one interface."""
    dev, sys_ = root / "dev", root / "sys"
    (dev / "v4l" / "by-id").mkdir(parents=True)
    usb = sys_ / "devices" / "usb1" / "1-3"
    (usb / "1-3:1.0").mkdir(parents=True)
    for name, value in (("idVendor", "046d"), ("idProduct", "082d"), ("serial", "ABC123")):
        (usb / name).write_text(value + "\n")
    for n in (0, 1):
        (dev / f"video{n}").write_text("")
        node = sys_ / "class" / "video4linux" / f"video{n}"
        node.mkdir(parents=True)
        (node / "name").write_text("HD Pro Webcam C920\n")
        (node / "index").write_text(f"{n}\n")
        (node / "device").symlink_to(usb / "1-3:1.0")
        (dev / "v4l" / "by-id" / CAM_BY_ID.replace("index0", f"index{n}")).symlink_to(f"../../video{n}")
    (dev / "video10").write_text("")  # sorted by number, not as text
    return Roots(dev=dev, sys=sys_)


def test_cameras_with_stable_names_usb_ids_and_formats_of_the_capture_node_only(tmp_path):
    roots = _camera_tree(tmp_path)
    asked = []

    def formats(node):
        asked.append(node)
        return discovery.parse_v4l2_formats(V4L2_OUTPUT), "v4l2-ctl"

    found = discovery.cameras(roots, formats=formats)
    assert [c.device for c in found] == [str(roots.dev / n) for n in ("video0", "video1", "video10")]
    capture, metadata, bare = found
    assert capture.by_id == (str(roots.dev / "v4l" / "by-id" / CAM_BY_ID),)
    assert capture.name == "HD Pro Webcam C920" and capture.index == 0
    assert capture.usb_id == "046d:082d" and capture.serial_number == "ABC123"
    assert [f.fourcc for f in capture.formats] == ["YUYV", "MJPG"]
    assert metadata.index == 1 and metadata.formats == () and metadata.formats_from == "metadata node"
    assert bare.usb_id is None and bare.by_id == ()
    assert asked == [str(roots.dev / "video0"), str(roots.dev / "video10")]


def test_v4l2_ctl_output_is_read_as_formats_sizes_and_rates():
    yuyv, mjpg = discovery.parse_v4l2_formats(V4L2_OUTPUT)
    assert yuyv == CameraFormat("YUYV", ((640, 480), (1920, 1080)), (30.0, 15.0, 5.0))
    assert mjpg == CameraFormat("MJPG", ((640, 480), (1920, 1080)), (30.0,))
    assert discovery.parse_v4l2_formats("") == ()


def test_can_detection_skips_virtual_unless_asked_and_bounds_a_slow_interface():
    release = threading.Event()

    def detect(name):
        if name == "pcan":
            release.wait(600)  # a vendor library that hangs (until the test is over)
            return []
        if name == "kvaser":
            raise OSError("canlib missing")
        return [{"interface": name, "channel": f"{name}0", "bitrate": 500000}]

    # Cut off: a search that waited for pcan would hang until `release`, and list it as
    # answering. The others answer at once; the cut-off leaves them time on a loaded machine.
    found = discovery.can_interfaces(timeout_s=2.0, detect=detect)
    release.set()
    assert found.searched == ("socketcan", "pcan", "kvaser", "slcan")
    assert found.timed_out == ("pcan",)
    assert [(c.interface, c.channel) for c in found.channels] == [("socketcan", "socketcan0"), ("slcan", "slcan0")]
    assert found.channels[0].extra == {"bitrate": "500000"}
    with_virtual = discovery.can_interfaces(("socketcan",), include_virtual=True, timeout_s=1.0, detect=detect)
    assert with_virtual.searched == ("socketcan", "virtual")


@pytest.mark.parametrize("interface", ["socketcan", "virtual"])
def test_python_can_detection_answers_here(interface):
    found = discovery.can_interfaces((interface,), timeout_s=5.0)
    assert found.timed_out == ()


def test_a_v4l2_ctl_that_hangs_is_cut_off(tmp_path, monkeypatch):
    fake = tmp_path / "bin" / "v4l2-ctl"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\nsleep 30\n")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake.parent}:/usr/bin:/bin")
    formats, source = discovery.camera_formats("/dev/video0", timeout_s=0.5)  # cut off, or 30 s and no note
    assert formats == () and "no answer within 0.5 s" in source


def test_without_v4l2_ctl_opencv_is_asked_and_a_node_it_cannot_open_has_no_formats(tmp_path, monkeypatch):
    monkeypatch.setattr(discovery.shutil, "which", lambda name: None)
    not_a_camera = tmp_path / "video0"
    not_a_camera.write_text("")
    formats, source = discovery.camera_formats(str(not_a_camera), timeout_s=5.0)
    assert formats == () and source.startswith("opencv")
