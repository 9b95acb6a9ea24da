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
