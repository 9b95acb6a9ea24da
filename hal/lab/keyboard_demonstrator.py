"""The person at the keyboard: the demonstrator for the real arm.

The terminal tells them what to place where and waits for Enter; while the robot makes
its attempts they press Enter the moment they see it pointing, then move the object to
the hand. The robot then finds the object again by vision, as with the scripted one.
"""

from __future__ import annotations

import select
import sys
from collections.abc import Mapping, Sequence
from typing import Any, TextIO

from hal.demonstrator import Demonstrator, Placement
from hal.types import JointState

INSTRUCTIONS = {
    Placement.NONE: "Take the object off the table, then press Enter.",
    Placement.IN_REACH: "Put the object on the table somewhere the arm can reach, then press Enter.",
    Placement.OUT_OF_REACH: (
        "Put the object on the table beyond the arm's reach (in front of it, not behind the "
        "backplane), then press Enter."
    ),
}


# What a resumed run asks for: the object back where the run last had it put.
AGAIN = {
    Placement.NONE: "Make sure the object is off the table, then press Enter.",
    Placement.IN_REACH: (
        "Put the object back where you last placed it, somewhere the arm can reach (a new spot "
        "within reach will do if you do not remember), then press Enter."
    ),
    Placement.OUT_OF_REACH: (
        "Put the object back where you last placed it, beyond the arm's reach, then press Enter."
    ),
}
HANDED_OVER = (
    "Put the object back beside the robot's hand, where you moved it after the robot pointed, "
    "then press Enter."
)


class KeyboardDemonstrator(Demonstrator):
    def __init__(self, stdin: TextIO | None = None, stdout: TextIO | None = None) -> None:
        self._in = stdin or sys.stdin
        self._out = stdout or sys.stdout
        self._announced = False

    def _say(self, text: str) -> None:
        print(f"[demonstrator] {text}", file=self._out, flush=True)

    def place(self, placement: Placement) -> None:
        self._say(INSTRUCTIONS[placement])
        if self._in.readline() == "":
            raise EOFError("demonstrator: standard input closed while waiting for a placement")
        self._announced = False

    def place_again(self, placement: Placement, *, handed_over: bool, note: Mapping[str, Any] | None,
                    seen_px: Sequence[float] | None = None) -> None:
        """The run is resuming: say so, and ask for the object where it was, then wait."""
        where = "" if seen_px is None else (
            f" (the camera saw it at pixel ({float(seen_px[0]):.0f}, {float(seen_px[1]):.0f}))")
        self._say("The run is resuming where it stopped." + ("" if handed_over else where))
        self._say(HANDED_OVER if handed_over else AGAIN[Placement(placement)])
        if self._in.readline() == "":
            raise EOFError("demonstrator: standard input closed while waiting for the object to be put back")
        self._announced = False

    def _pressed(self) -> bool:
        try:
            ready, _, _ = select.select([self._in], [], [], 0)
        except (ValueError, OSError, TypeError):
            ready = [self._in]  # not a selectable stream (a test's StringIO): just read
        if not ready:
            return False
        line = self._in.readline()
        if line == "":
            raise EOFError("demonstrator: standard input closed during the attempts")
        return True

    def watch(self, state: JointState) -> bool:
        if not self._announced:
            self._say("Press Enter when you see the robot pointing at the object; then move the "
                      "object to its hand and press Enter again.")
            self._announced = True
        if not self._pressed():
            return False
        self._say("Move the object under the robot's hand now, then press Enter.")
        if self._in.readline() == "":
            raise EOFError("demonstrator: standard input closed while moving the object")
        self._announced = False
        return True
