"""How a process of the command line logs: our own lines at the level asked for; the
libraries' (canopen logs every SDO at INFO) only from warnings up, unless everything is asked
for with `debug`. One function, for `pointing` and for a sweep's run process alike."""

from __future__ import annotations

import logging
import os
import sys
import warnings

LEVELS = ("debug", "info", "warning", "error")


def configure(level: str = "info") -> None:
    """Log to stderr at `level` (one of LEVELS) for `pointing.*`, WARNING for the rest."""
    name = level.upper()
    logging.basicConfig(level="DEBUG" if name == "DEBUG" else "WARNING",
                        format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S", stream=sys.stderr)
    logging.getLogger("pointing").setLevel(name)


OURS = r"(firmware_iface|hal|segmentation|sim_backend|pointing|calibration)(\.|$)"


def quiet_third_party() -> None:
    """Keep the libraries' own warnings off the terminal (OpenCV's native log, which names
    every backend it tried when a camera is missing, and Python warnings raised in other
    packages): our one line says what went wrong. `--debug` leaves them all on."""
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")  # read when cv2 is first imported
    if "cv2" in sys.modules:  # already imported (a script calling main): tell it directly
        sys.modules["cv2"].utils.logging.setLogLevel(sys.modules["cv2"].utils.logging.LOG_LEVEL_ERROR)
    warnings.filterwarnings("ignore")
    warnings.filterwarnings("default", module=OURS)
