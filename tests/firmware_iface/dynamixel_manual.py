"""What each X-series model's e-manual page says, for the Dynamixel tests to hold our tables to.

Written here from the pages (ROBOTIS-GIT/emanual, docs/en/dxl/x/<model>.md; the commits are in
firmware_iface/dynamixel/models.py), not from our tables, so a wrong number there fails a test.
"""

from __future__ import annotations

# name: (model number, current limit range or None when it has no current control, velocity
# limit range and factory value, voltage limit range)
MANUAL_MODELS: dict[str, tuple[int, tuple[int, int] | None, tuple[int, int, int], tuple[int, int]]] = {
    "XM430-W350": (1020, (0, 1193), (0, 1023, 200), (95, 160)),
    "XM430-W210": (1030, (0, 1193), (0, 1023, 330), (95, 160)),
    "XH430-W350": (1000, (0, 648), (0, 1023, 130), (95, 160)),
    "XH430-W210": (1010, (0, 648), (0, 1023, 210), (95, 160)),
    "XM540-W270": (1120, (0, 2047), (0, 1023, 128), (95, 160)),
    "XM540-W150": (1130, (0, 2047), (0, 1023, 230), (95, 160)),
    "XL430-W250": (1060, None, (0, 1023, 265), (60, 140)),
    "XC430-W150": (1070, None, (0, 1023, 460), (60, 160)),
    "XL330-M288": (1200, (0, 1750), (0, 2047, 445), (31, 70)),
}
