import io
import os

import numpy as np
import pytest

from hal.demonstrator import Placement
from hal.lab.keyboard_demonstrator import KeyboardDemonstrator
from hal.types import JointState

STATE = JointState(("j1", "j2"), np.radians([60.0, 180.0]), 0.0)


def test_placement_prompts_and_waits_for_enter():
    out = io.StringIO()
    person = KeyboardDemonstrator(io.StringIO("\n"), out)
    person.place(Placement.OUT_OF_REACH)
    assert "beyond the arm's reach" in out.getvalue()


def test_watch_is_false_until_the_person_presses_enter_on_a_real_pipe():
    read_fd, write_fd = os.pipe()
    with os.fdopen(read_fd, "r") as stdin, os.fdopen(write_fd, "w") as typing:
        out = io.StringIO()
        person = KeyboardDemonstrator(stdin, out)
        assert person.watch(STATE) is False  # nothing typed yet: the robot keeps trying
        assert "Press Enter when you see the robot pointing" in out.getvalue()
        typing.write("\n\n")  # saw pointing, then moved the object
        typing.flush()
        assert person.watch(STATE) is True
        assert "Move the object under the robot's hand" in out.getvalue()


def test_closed_input_is_an_error_not_a_hang():
    person = KeyboardDemonstrator(io.StringIO(""), io.StringIO())
    with pytest.raises(EOFError, match="standard input closed"):
        person.place(Placement.IN_REACH)


def test_a_resumed_run_asks_for_the_object_back_where_it_was_and_waits():
    out = io.StringIO()
    typed = io.StringIO("\n")
    person = KeyboardDemonstrator(typed, out)
    person.place_again(Placement.OUT_OF_REACH, handed_over=False, note=None, seen_px=[412.4, 133.6])
    said = out.getvalue()
    assert "The run is resuming" in said and "(the camera saw it at pixel (412, 134))" in said
    assert "back where you last placed it, beyond the arm's reach" in said
    assert typed.read() == ""  # Enter was waited for


def test_an_object_handed_over_is_asked_back_beside_the_hand():
    out = io.StringIO()
    KeyboardDemonstrator(io.StringIO("\n"), out).place_again(Placement.OUT_OF_REACH, handed_over=True, note=None)
    assert "beside the robot's hand" in out.getvalue() and "pixel" not in out.getvalue()


def test_closed_input_while_putting_the_object_back_is_an_error_not_a_hang():
    person = KeyboardDemonstrator(io.StringIO(""), io.StringIO())
    with pytest.raises(EOFError, match="put back"):
        person.place_again(Placement.IN_REACH, handed_over=False, note=None)
