"""The person at the keyboard: prompts that say where the session is, answers, undo, closed input.

Typed input is a StringIO or a real pipe; a held pose is waited for through the
demonstrator's `wait` hook, which the tests answer at once (no wall-clock wait)."""

import io
import os

import numpy as np
import pytest

from hal.demonstrator import InputClosed, PersonSpec, Placement, Spot
from hal.errors import HalError
from hal.lab.keyboard_demonstrator import KeyboardDemonstrator
from hal.types import JointState

STATE = JointState(("j1", "j2"), np.radians([60.0, 180.0]), 0.0)


class Hands:
    """A stagehand that notes what it was asked to do."""

    def __init__(self) -> None:
        self.done: list[tuple] = []

    def place(self, placement):
        self.done.append(("place", placement))

    def hand_over(self, joints):
        self.done.append(("hand_over", tuple(np.round(np.degrees(joints), 3))))

    def place_at(self, xy):
        self.done.append(("place_at", tuple(xy)))

    def place_again(self, placement, *, handed_over, note, seen_px=None):
        self.done.append(("place_again", placement, handed_over))


def person(typed: str, **kwargs):
    out = io.StringIO()
    return KeyboardDemonstrator(io.StringIO(typed), out, **kwargs), out


def test_placement_prompts_and_waits_for_enter():
    demo, out = person("\n")
    demo.place(Placement.OUT_OF_REACH)
    assert "beyond the arm's reach" in out.getvalue()


def test_every_prompt_says_the_stage_the_episode_and_the_attempt():
    demo, out = person("\n\n")
    demo.observe({"kind": "run", "episodes": 10, "stage": "a_babbling", "episode": 0, "view": "/tmp/run/view.jpg"})
    demo.observe({"kind": "stage", "from": "b_reach_in_range", "to": "c_attempt"})
    demo.place(Placement.OUT_OF_REACH)
    assert demo.watch(STATE) is False
    said = out.getvalue()
    assert "You are the demonstrator for 10 pointing episodes" in said
    assert "/tmp/run/view.jpg" in said
    assert "[stage c, attempts · episode 1 of 10] Put the object on the table beyond" in said
    assert "[stage c, attempts · episode 1 of 10 · attempt 1] The arm stopped at J1 60.0°, J2 180.0°" in said


def test_news_says_what_just_happened():
    demo, out = person("")
    demo.observe({"kind": "run", "episodes": 3, "stage": "b_reach_in_range", "episode": 0})
    demo.observe({"kind": "reach", "covered": False, "how": "distance", "distance_px": 23.4})
    demo.observe({"kind": "reach", "covered": True, "how": "vanished", "distance_px": None})
    demo.observe({"kind": "stage", "from": "b_reach_in_range", "to": "c_attempt"})
    demo.observe({"kind": "gave_up", "episode": 0, "attempts": 400})
    demo.observe({"kind": "episode", "episode": 0, "attempts": 400, "success": False})
    demo.observe({"kind": "capture", "covered": False, "how": "object_hidden", "try": 1})
    said = out.getvalue()
    assert "missed the object by 23 px" in said and "covered the object" in said
    assert "tries to reach objects you place beyond its reach" in said
    assert "400 attempts without pointing" in said
    assert "Episode 1 of 3 is over after 400 attempts: the object was not captured" in said
    assert "hidden under the arm" in said
    assert "episode 2 of 3" in said  # the next prompt's place


def test_asked_after_each_attempt_p_says_pointing_and_the_stagehand_hands_over():
    hands = Hands()
    demo, out = person("\nmaybe\np\n\n", stagehand=hands)
    assert demo.watch(STATE) is False  # Enter: not pointing
    assert demo.watch(STATE) is True  # an unknown answer is asked again, then p
    assert "Type p and Enter if the arm points" in out.getvalue()
    assert hands.done == [("hand_over", (60.0, 180.0))]


def test_undo_takes_a_mistaken_answer_back():
    hands = Hands()
    demo, out = person("p\nundo\n", stagehand=hands)
    assert demo.watch(STATE) is False
    assert "Taken back" in out.getvalue()
    assert hands.done == []


def test_held_pose_enter_within_the_hold_says_pointing():
    read_fd, write_fd = os.pipe()
    waited: list[float] = []

    def ready(stream, seconds):
        waited.append(seconds)
        return bool(__import__("select").select([stream], [], [], 0)[0])

    with os.fdopen(read_fd, "r") as stdin, os.fdopen(write_fd, "w") as typing:
        out = io.StringIO()
        demo = KeyboardDemonstrator(stdin, out, spec=PersonSpec("hold", 2.5), wait=ready)
        assert demo.watch(STATE) is False  # nothing typed within the hold: the robot keeps trying
        assert "Press Enter the moment you see it pointing; each pose is held 2.5 s" in out.getvalue()
        typing.write("\n\n")  # saw pointing, then moved the object
        typing.flush()
        assert demo.watch(STATE) is True
        assert "You pressed Enter at J1 60.0°, J2 180.0°" in out.getvalue()
        assert waited == [2.5, 2.5]


def test_an_evaluation_spot_is_told_in_centimetres_and_placed_by_the_stagehand():
    hands = Hands()
    demo, out = person("\n", stagehand=hands)
    demo.place_at(Spot((-0.0125, 0.3), "point", 2, 10))
    said = out.getvalue()
    assert "[evaluation, pointing target 2 of 10]" in said
    assert "x = -1.2 cm" in said and "y = +30.0 cm" in said
    assert hands.done == [("place_at", (-0.0125, 0.3))]


def test_an_unseen_object_is_asked_to_be_put_in_view():
    demo, out = person("\n")
    assert demo.unseen("no object in view for the reach") is True
    assert "does not see the object (no object in view for the reach)" in out.getvalue()


def test_closed_input_is_a_device_of_the_session_gone_not_a_hang():
    demo, _ = person("")
    with pytest.raises(InputClosed, match="standard input closed") as raised:
        demo.place(Placement.IN_REACH)
    assert isinstance(raised.value, HalError) and isinstance(raised.value, EOFError)
    with pytest.raises(EOFError, match="during the attempts"):
        person("")[0].watch(STATE)


def test_a_resumed_run_asks_for_the_object_back_where_it_was_and_waits():
    typed = io.StringIO("\n")
    out = io.StringIO()
    demo = KeyboardDemonstrator(typed, out)
    demo.place_again(Placement.OUT_OF_REACH, handed_over=False, note=None, seen_px=[412.4, 133.6])
    said = out.getvalue()
    assert "The run is resuming" in said and "(the camera saw it at pixel (412, 134))" in said
    assert "back where you last placed it, beyond the arm's reach" in said
    assert typed.read() == ""  # Enter was waited for


def test_an_object_handed_over_is_asked_back_beside_the_hand():
    demo, out = person("\n")
    demo.place_again(Placement.OUT_OF_REACH, handed_over=True, note=None)
    assert "beside the robot's hand" in out.getvalue() and "pixel" not in out.getvalue()


def test_closed_input_while_putting_the_object_back_is_an_error_not_a_hang():
    demo, _ = person("")
    with pytest.raises(EOFError, match="put back"):
        demo.place_again(Placement.IN_REACH, handed_over=False, note=None)
