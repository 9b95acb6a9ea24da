"""The human demonstrator is part of the robot's world, so the HAL gives it an interface.

The scripted one lives in the simulator; the person at the keyboard is in
`hal.lab.keyboard_demonstrator`. The learner sees only this interface.

A run records what the demonstrator was last asked to do (the placement in force, whether
the object has since been handed to the robot's hand, and the demonstrator's own `note` of
where it put it), so that a run resumed where nothing could save the world (a lab) has the
same placement made again with `place_again`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from enum import Enum
from typing import Any

from hal.types import JointState


class Placement(str, Enum):
    """Where the LCAS stage asks the demonstrator to put the object."""

    NONE = "none"  # take the object away (babbling)
    IN_REACH = "in_reach"
    OUT_OF_REACH = "out_of_reach"  # beyond reach, where a pointing pose exists


class Demonstrator(ABC):
    @abstractmethod
    def place(self, placement: Placement) -> None:
        """Put (or have a person put) the object as asked; returns once it is in place."""

    @abstractmethod
    def watch(self, state: JointState) -> bool:
        """Look at the arm once. True when the demonstrator saw pointing and moved the object
        to the hand, which the robot must then find again by vision."""

    def note(self) -> dict[str, Any] | None:
        """Where this demonstrator put the object last (by `place`, or by handing it over in
        `watch`), as plain JSON values a checkpoint can keep; None (the default): it knows no
        more than what it was asked (a person)."""
        return None

    def place_again(self, placement: Placement, *, handed_over: bool, note: Mapping[str, Any] | None,
                    seen_px: Sequence[float] | None = None) -> None:
        """Make a placement that was in force when a run stopped once more: `placement` as
        `place` made it, then handed over to the hand when `handed_over`. `note` is what
        `note()` said then (None when the run did not record one), `seen_px` where the robot
        saw the object, if it remembers. Returns once the object is back. By default the
        placement is simply asked for again."""
        self.place(placement)
