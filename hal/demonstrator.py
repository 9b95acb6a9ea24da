"""The human demonstrator is part of the robot's world, so the HAL gives it an interface.

The scripted one lives in the simulator; the person at the keyboard is in
`hal.lab.keyboard_demonstrator`. The learner sees only this interface.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from enum import Enum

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
