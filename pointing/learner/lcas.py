"""The LCAS constraint schedule of the paper's section 3.3 as an explicit state machine.

Stages (a) to (e) are states; saturation and the demonstrator's reaction are the events
that move between them; (f), "back to (c) with a new object", is the transition out of (e).
Every transition lifts or restores a constraint, and the excitation G restarts at G0.
"""

from __future__ import annotations

from enum import Enum


class Stage(str, Enum):
    A_BABBLING = "a_babbling"  # stimuli at the hand only; motor babbling trains the MRAN
    B_REACH = "b_reach_in_range"  # an object placed within reach
    C_ATTEMPT = "c_attempt"  # an object out of reach; Q-learning at low temperature
    D_RANDOM = "d_random"  # the robot raised the temperature itself: random moves
    E_INTERACTION = "e_interaction"  # the demonstrator recognised pointing and helped


class Event(str, Enum):
    SATURATED = "saturated"
    INTERACTION = "interaction"  # the demonstrator moved the object to the hand
    CAPTURED = "captured"  # the robot found the object at its hand and stored the pattern
    GAVE_UP = "gave_up"  # too many attempts: the demonstrator takes the object away


# (stage, event) -> next stage. Anything absent is a programming error, not a user error.
TRANSITIONS: dict[tuple[Stage, Event], Stage] = {
    (Stage.A_BABBLING, Event.SATURATED): Stage.B_REACH,
    (Stage.B_REACH, Event.SATURATED): Stage.C_ATTEMPT,
    (Stage.C_ATTEMPT, Event.SATURATED): Stage.D_RANDOM,
    (Stage.C_ATTEMPT, Event.INTERACTION): Stage.E_INTERACTION,
    (Stage.D_RANDOM, Event.INTERACTION): Stage.E_INTERACTION,
    (Stage.D_RANDOM, Event.SATURATED): Stage.D_RANDOM,  # no constraint left to lift
    (Stage.E_INTERACTION, Event.CAPTURED): Stage.C_ATTEMPT,  # (f): a new object
    (Stage.C_ATTEMPT, Event.GAVE_UP): Stage.C_ATTEMPT,
    (Stage.D_RANDOM, Event.GAVE_UP): Stage.C_ATTEMPT,
}

# Stages whose saturation sends the arm to the rest area: the demonstrator's cue.
REST_ON_SATURATION = frozenset({Stage.A_BABBLING, Stage.B_REACH})


def next_stage(stage: Stage, event: Event) -> Stage:
    try:
        return TRANSITIONS[(stage, event)]
    except KeyError:
        raise ValueError(f"LCAS: no transition from {stage.value} on {event.value}") from None
