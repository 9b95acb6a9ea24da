"""How a process of the command line logs: our own lines at the level asked for; the
libraries' (canopen logs every SDO at INFO) only from warnings up, unless everything is asked
for with `debug`. One function, for `pointing` and for a sweep's run process alike."""

from __future__ import annotations

import logging
import sys

LEVELS = ("debug", "info", "warning", "error")


def configure(level: str = "info") -> None:
    """Log to stderr at `level` (one of LEVELS) for `pointing.*`, WARNING for the rest."""
    name = level.upper()
    logging.basicConfig(level="DEBUG" if name == "DEBUG" else "WARNING",
                        format="%(asctime)s %(name)s: %(message)s", datefmt="%H:%M:%S", stream=sys.stderr)
    logging.getLogger("pointing").setLevel(name)
