"""The HAL's value types keep their arrays read-only, and share only arrays nothing can change."""

from __future__ import annotations

import numpy as np
import pytest

from hal.types import CommandResult, JointState, frozen


def test_a_writable_array_is_copied_read_only_and_a_frozen_one_is_shared() -> None:
    values = np.array([0.1, 0.2])
    copy = frozen(values)
    values[0] = 9.0
    assert copy.tolist() == [0.1, 0.2] and not copy.flags.writeable
    assert frozen(copy) is copy
    with pytest.raises(ValueError):
        copy[0] = 1.0


def test_a_read_only_view_of_a_writable_array_is_copied() -> None:
    base = np.array([1.0, 2.0, 3.0])
    view = base[:2]
    view.setflags(write=False)
    kept = frozen(view)
    base[0] = -1.0  # the view sees this; what was kept must not
    assert kept is not view and kept.tolist() == [1.0, 2.0]
    assert frozen(np.array([1, 2])).dtype == np.float64  # ints are made floats, not shared


def test_joint_states_and_command_results_share_a_frozen_set_point() -> None:
    sent = frozen([0.5, 1.0])
    result = CommandResult(sent, sent, False)
    state = JointState(("j1", "j2"), sent, 0.0)
    assert result.requested is sent and result.sent is sent and state.positions is sent
    measured = np.array([0.5, 1.0])
    state = JointState(("j1", "j2"), measured, 0.0)
    assert state.positions is not measured and not state.positions.flags.writeable
