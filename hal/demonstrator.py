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
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from enum import Enum
from typing import Any, Literal, Protocol

import numpy as np

from hal.errors import HalError
from hal.types import JointState


class InputClosed(HalError, EOFError):
    """The person's terminal closed while the run waited for them: a device of the session is
    gone, so the run stops as at any device fault (checkpointed, resumable)."""


class _Wait:
    """Whether the process waits on the person's input, and a stop noted that must end it."""

    waiting = False
    pending: BaseException | None = None


@contextmanager
def waiting_for_person() -> Iterator[None]:
    """Marks a wait on the person's input. A run notes SIGINT and SIGTERM and stops at the next
    tick boundary, but a person who presses Ctrl-C at a prompt is not going to press Enter
    first: a stop asked for during such a wait (`interrupt_person`), or just before it, ends
    the wait by raising it."""
    if _Wait.pending is not None:
        stop, _Wait.pending = _Wait.pending, None
        raise stop
    _Wait.waiting = True
    try:
        yield
    finally:
        _Wait.waiting = False


def interrupt_person(stop: BaseException | None) -> None:
    """Raise `stop` now if the process waits on the person (a signal handler calls this), else at
    the start of the next wait; None withdraws a stop not yet raised."""
    if stop is not None and _Wait.waiting:
        raise stop
    _Wait.pending = stop


class Placement(str, Enum):
    """Where the LCAS stage asks the demonstrator to put the object."""

    NONE = "none"  # take the object away (babbling)
    IN_REACH = "in_reach"
    OUT_OF_REACH = "out_of_reach"  # beyond reach, where a pointing pose exists


@dataclass(frozen=True)
class PersonSpec:
    """How the person at the keyboard watches the attempts (config `[demonstrator]`).

    `watch = "ask"`: after each attempt the arm holds still and the terminal asks whether it
    points (Enter: no; p: yes), so an answer always belongs to the pose it was given for.
    `"hold"`: the arm holds each attempt `hold_s` seconds of wall time and a press of Enter in
    that time says it points, as a person watching the arm move would react."""

    watch: Literal["ask", "hold"] = "ask"
    hold_s: float = 1.0


@dataclass(frozen=True)
class Spot:
    """A fresh target the evaluation asks for, in table metres (x along the backplane from the
    shoulder, y out into the workspace), and what it is for."""

    xy: tuple[float, float]
    test: Literal["reach", "point"]
    index: int  # 1-based, of `count`
    count: int


class Stagehand(Protocol):
    """The hands of a simulated person: what the simulator does on the table once the person at
    the keyboard of a rehearsal confirms they would have done it (the lab's person uses their own)."""

    def place(self, placement: Placement) -> None:
        """Put the object as a placement of this kind asks."""
        ...

    def hand_over(self, joints: np.ndarray) -> None:
        """Move the object beside the hand of the arm standing at `joints` (rad)."""
        ...

    def place_at(self, xy: np.ndarray) -> None:
        """Put the object at table point `xy` (m)."""
        ...

    def place_again(self, placement: Placement, *, handed_over: bool, note: Mapping[str, Any] | None,
                    seen_px: Sequence[float] | None = None) -> None:
        """Make a placement in force when a run stopped once more (see `Demonstrator.place_again`)."""
        ...


class Demonstrator(ABC):
    @abstractmethod
    def place(self, placement: Placement) -> None:
        """Put (or have a person put) the object as asked; returns once it is in place.

        Raises InputClosed (the person's input ended), KeyboardInterrupt (a stop at the prompt)."""

    @abstractmethod
    def watch(self, state: JointState) -> bool:
        """Look at the arm once. True when the demonstrator saw pointing and moved the object
        to the hand, which the robot must then find again by vision.

        Raises InputClosed (the person's input ended), KeyboardInterrupt (a stop at the prompt)."""

    def note(self) -> dict[str, Any] | None:
        """Where this demonstrator put the object last (by `place`, or by handing it over in
        `watch`), as plain JSON values a checkpoint can keep; None (the default): it knows no
        more than what it was asked (a person). Raises nothing."""
        return None

    def place_again(self, placement: Placement, *, handed_over: bool, note: Mapping[str, Any] | None,
                    seen_px: Sequence[float] | None = None) -> None:
        """Make a placement that was in force when a run stopped once more: `placement` as
        `place` made it, then handed over to the hand when `handed_over`. `note` is what
        `note()` said then (None when the run did not record one), `seen_px` where the robot
        saw the object, if it remembers. Returns once the object is back. By default the
        placement is simply asked for again. Raises what `place` raises."""
        self.place(placement)

    def place_at(self, spot: Spot) -> None:
        """Put the object at `spot` (the camera evaluation's fresh targets). Returns once it is
        there. Raises NotImplementedError where the demonstrator cannot."""
        raise NotImplementedError(f"{type(self).__name__} cannot place the object at a given spot")

    def unseen(self, problem: str) -> bool:
        """The robot looked for the object just placed and did not find it (`problem` says why).
        True: it was put right, look again; False (the default): the robot cannot go on, and the
        look's `VisionLost` stands. Raises what `place` raises."""
        return False

    def observe(self, event: Mapping[str, Any]) -> None:
        """What just happened in the run, an entry of its event log (`kind`, `stage`, `tick`, and
        the kind's fields): a person's terminal tells the person; others need not listen.
        Raises nothing."""
        return None
