"""The person at the keyboard: the demonstrator for the real arm, and for a rehearsal of it.

The terminal is the person's companion through the session: every prompt says where the
session is (stage, episode k of N, attempt j), what just happened (the run's events as they
come: covered or not, pointing recognised, a capture that failed and why, an episode that ran
out of attempts) and what to do next. Placements wait for Enter. After each attempt the
person says whether the arm points (`PersonSpec.watch`: asked after each attempt, or Enter
within a held pose); then they move the object to the hand, or type `undo` to take a mistaken
answer back. Ctrl-C stops the run at the next tick, safely and resumably, as everywhere.

In a rehearsal (a person on a simulated backend) a `Stagehand` does on the simulated table
what the person confirms they would have done; nothing else changes.
"""

from __future__ import annotations

import math
import select
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TextIO

import numpy as np

from hal.demonstrator import Demonstrator, InputClosed, PersonSpec, Placement, Spot, Stagehand, waiting_for_person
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
POINTING = ("it points when its elbow is straight and its hand lies on the line from its eye (on the "
            "backplane, beside the shoulder) to the object")

STAGES = {"a_babbling": "stage a, babbling", "b_reach_in_range": "stage b, reaching",
          "c_attempt": "stage c, attempts", "d_random": "stage d, random attempts",
          "e_interaction": "stage e, capture"}

# What each change of stage means to the person at the table.
STAGE_NEWS = {
    "b_reach_in_range": "Babbling is over: now the robot learns to reach objects you place within its reach.",
    "c_attempt": "Now the robot tries to reach objects you place beyond its reach.",
    "d_random": "The robot has found no closer pose; it now tries moves at random (the temperature is up).",
    "e_interaction": "The robot looks for the object you handed over and tries to capture it.",
}
YES, NO = ("p", "y", "yes"), ("", "n", "no")


def _degrees(state: JointState) -> str:
    return ", ".join(f"{name.upper()} {math.degrees(float(v)):.1f}°" for name, v in zip(state.names, state.positions))


def _cm(value_m: float) -> str:
    return f"{value_m * 100:+.1f} cm"


class KeyboardDemonstrator(Demonstrator):
    """The person at the keyboard. `stdin`/`stdout` default to the process's; `spec` says how
    they watch; `stagehand` acts out on a simulated table what they confirm (a rehearsal).

    Each method raises EOFError when the input closes while it waits (a session without a
    person is refused, never run blind)."""

    def __init__(self, stdin: TextIO | None = None, stdout: TextIO | None = None, *,
                 spec: PersonSpec | None = None, stagehand: Stagehand | None = None,
                 wait: Callable[[TextIO, float], bool] | None = None) -> None:
        self._in = stdin or sys.stdin
        self._out = stdout or sys.stdout
        self.spec = spec or PersonSpec()
        self.stagehand = stagehand
        self._wait = wait or _line_waiting
        self._announced = False
        self.stage = "a_babbling"
        self.episodes: int | None = None
        self.episode = 0  # 0-based, as the run counts them
        self.attempt = 0  # in the current episode
        self.placements = 0  # in the current reaching stage
        self.evaluating: Spot | None = None

    # --- talking ------------------------------------------------------------------------
    def _where(self) -> str:
        if self.evaluating is not None:
            spot = self.evaluating
            return f"evaluation, {'reach' if spot.test == 'reach' else 'pointing'} target {spot.index} of {spot.count}"
        parts = [STAGES.get(self.stage, self.stage)]
        if self.stage == "b_reach_in_range" and self.placements:
            parts.append(f"placement {self.placements}")
        elif self.stage in ("c_attempt", "d_random", "e_interaction"):
            parts.append(f"episode {self.episode + 1}" + (f" of {self.episodes}" if self.episodes else ""))
            if self.attempt:
                parts.append(f"attempt {self.attempt}")
        return " · ".join(parts)

    def _say(self, text: str) -> None:
        print(f"[{self._where()}] {text}", file=self._out, flush=True)

    def _ask(self, text: str, waiting_for: str) -> str:
        self._say(text)
        with waiting_for_person():
            line = self._in.readline()
        if line == "":
            raise InputClosed("terminal", f"standard input closed while waiting for {waiting_for}")
        return line.strip().lower()

    # --- the run's news -----------------------------------------------------------------
    def observe(self, event: Mapping[str, Any]) -> None:
        kind = event.get("kind")
        if kind == "run":
            self.episodes = event.get("episodes")
            self.stage, self.episode = str(event.get("stage", self.stage)), int(event.get("episode", 0))
            self._introduce(event)
            return
        told = _NEWS.get(str(kind))
        if told is not None:
            text = told(self, event)
            if text:
                self._say(text)

    def _introduce(self, event: Mapping[str, Any]) -> None:
        self._say(f"You are the demonstrator for {self.episodes} pointing episodes. The terminal tells you what "
                  "to place where and asks what you see; Ctrl-C stops the run safely, and "
                  "`pointing run --resume DIR` goes on from there.")
        if event.get("view"):
            self._say(f"The camera's latest frame is kept in {event['view']} (an image viewer that reloads shows "
                      "the arm as the robot sees it).")
        if event.get("live"):
            self._say(f"The session is live at {event['live']} (Foxglove: Open connection, Foxglove WebSocket).")

    def _on_stage(self, event: Mapping[str, Any]) -> str | None:
        new, old = str(event.get("to")), self.stage
        self.stage, self.placements = new, 0 if new != old else self.placements
        if new == old:
            return None
        return STAGE_NEWS.get(new)

    def _on_reach(self, event: Mapping[str, Any]) -> str:
        if event.get("covered"):
            return "The hand covered the object."
        distance = event.get("distance_px")
        off = "" if distance is None else f" by {float(distance):.0f} px"
        return f"The hand missed the object{off}."

    def _on_episode(self, event: Mapping[str, Any]) -> None:
        n = int(event.get("episode", self.episode)) + 1
        how = "the robot captured the object" if event.get("success") else "the object was not captured"
        of = f" of {self.episodes}" if self.episodes else ""
        self._say(f"Episode {n}{of} is over after {_attempts(event)}: {how}.")
        self.episode, self.attempt = n, 0

    def _on_capture(self, event: Mapping[str, Any]) -> str:
        if event.get("covered"):
            return "The robot captured the object: it learns this pointing gesture."
        why = {"object_hidden": "the object is hidden under the arm; it looks again from the rest pose"}.get(
            str(event.get("how")), f"it missed ({event.get('how')})")
        return f"Capture try {event.get('try')} failed: {why}."

    # --- Demonstrator -------------------------------------------------------------------
    def place(self, placement: Placement) -> None:
        placement = Placement(placement)
        if placement is Placement.IN_REACH:
            self.placements += 1
        self._ask(INSTRUCTIONS[placement], "a placement")
        if self.stagehand is not None:
            self.stagehand.place(placement)
        self._announced = False

    def place_at(self, spot: Spot) -> None:
        if spot.index == 1:
            self.evaluating = spot
            self._say(f"Now the evaluation: {spot.count} {'reachable' if spot.test == 'reach' else 'out-of-reach'} "
                      "spots, one at a time. The arm waits at rest while you place the object where the terminal "
                      "says (measure from the shoulder's axis), then it reaches or points by what it learned alone.")
        self.evaluating = spot
        x, y = spot.xy
        what = "within the arm's reach" if spot.test == "reach" else "beyond the arm's reach"
        self._ask(f"Put the object {what} at x = {_cm(x)} along the backplane from the shoulder (negative: "
                  f"toward the eye's side) and y = {_cm(y)} out from the backplane, then press Enter.",
                  "an evaluation placement")
        if self.stagehand is not None:
            self.stagehand.place_at(np.array(spot.xy))

    def place_again(self, placement: Placement, *, handed_over: bool, note: Mapping[str, Any] | None,
                    seen_px: Sequence[float] | None = None) -> None:
        """The run is resuming: say so, and ask for the object where it was, then wait."""
        where = "" if seen_px is None else (
            f" (the camera saw it at pixel ({float(seen_px[0]):.0f}, {float(seen_px[1]):.0f}))")
        self._say("The run is resuming where it stopped." + ("" if handed_over else where))
        self._ask(HANDED_OVER if handed_over else AGAIN[Placement(placement)], "the object to be put back")
        if self.stagehand is not None:
            self.stagehand.place_again(placement, handed_over=handed_over, note=note, seen_px=seen_px)
        self._announced = False

    def unseen(self, problem: str) -> bool:
        self._ask(f"The camera does not see the object ({problem}). Put it on the table in full view, "
                  "not under the arm, then press Enter.", "the object to be put in view")
        return True

    def watch(self, state: JointState) -> bool:
        self.attempt += 1
        if self.spec.watch == "ask":
            if not self._asked(state):
                return False
        elif not self._held(state):
            return False
        return self._handed_over(state)

    def _asked(self, state: JointState) -> bool:
        text = f"The arm stopped at {_degrees(state)}. Is it pointing at the object? Type p and Enter: yes; Enter: no."
        while True:
            answer = self._ask(text, "an answer during the attempts")
            if answer in YES:
                return True
            if answer in NO:
                return False
            text = "Type p and Enter if the arm points at the object; just Enter if it does not."

    def _held(self, state: JointState) -> bool:
        if not self._announced:
            self._say(f"Watch the arm: {POINTING}. Press Enter the moment you see it pointing; each pose "
                      f"is held {self.spec.hold_s:g} s.")
            self._announced = True
        with waiting_for_person():
            if not self._wait(self._in, self.spec.hold_s):
                return False
            line = self._in.readline()
        if line == "":
            raise InputClosed("terminal", "standard input closed during the attempts")
        self._say(f"You pressed Enter at {_degrees(state)}.")
        return True

    def _handed_over(self, state: JointState) -> bool:
        answer = self._ask("You saw it pointing. Move the object under the robot's hand now, where it can reach "
                           "it, then press Enter (or type undo if you answered by mistake).", "the object to be moved")
        if answer == "undo":
            self._say("Taken back: the robot goes on trying.")
            return False
        if self.stagehand is not None:
            self.stagehand.hand_over(state.positions)
        self._announced = False
        return True


def _line_waiting(stream: TextIO, seconds: float) -> bool:
    """Whether a line can be read from `stream` within `seconds` of wall time (a held pose)."""
    try:
        ready, _, _ = select.select([stream], [], [], seconds)
    except (ValueError, OSError, TypeError):
        return True  # not a selectable stream (a test's StringIO): just read
    return bool(ready)


def _attempts(event: Mapping[str, Any]) -> str:
    n = event.get("attempts")
    return f"{n} attempt{'' if n == 1 else 's'}"


def _gave_up(person: KeyboardDemonstrator, event: Mapping[str, Any]) -> str:
    return f"The robot made {_attempts(event)} without pointing, the most an episode allows."


def _interaction(person: KeyboardDemonstrator, event: Mapping[str, Any]) -> str:
    return f"You recognised pointing after {_attempts(event)}."


def _saturated(person: KeyboardDemonstrator, event: Mapping[str, Any]) -> str | None:
    if event.get("stage") in ("a_babbling", "b_reach_in_range"):
        return "The robot is saturated: its arm goes to the rest area, its sign for a new placement."
    return None


def _evaluated(person: KeyboardDemonstrator, event: Mapping[str, Any]) -> str:
    if event.get("test") == "reach":
        return f"Reach: {'covered' if event.get('covered') else 'not covered'}, {event.get('error_px')} px off."
    return (f"Pointing: {'yes' if event.get('points') else 'no'} (the hand is {event.get('angle_deg')}° off the "
            "line from the eye to the object).")


def _fault(person: KeyboardDemonstrator, event: Mapping[str, Any]) -> str:
    return f"The arm stopped: {event.get('device')}: {event.get('message')}. The run keeps what it learned."


_NEWS: dict[str, Callable[[KeyboardDemonstrator, Mapping[str, Any]], str | None]] = {
    "stage": KeyboardDemonstrator._on_stage,
    "reach": KeyboardDemonstrator._on_reach,
    "episode": KeyboardDemonstrator._on_episode,
    "capture": KeyboardDemonstrator._on_capture,
    "gave_up": _gave_up,
    "interaction": _interaction,
    "saturated": _saturated,
    "evaluated": _evaluated,
    "fault": _fault,
}
