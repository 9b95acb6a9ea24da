"""Habituation (Eq. 10) and saturation (Eq. 9) on hand-checked numbers."""

from __future__ import annotations

import json

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal.config_schema import ConfigError
from pointing.learner.habituation import Habituation, Saturation


def familiar(n: int) -> Habituation:
    h = Habituation()
    for _ in range(n):
        h.step(1)
    return h


def test_familiar_stimuli_make_g_fall_by_hand_computed_steps() -> None:
    # G(1) = 1 + (0.9 * 0 - 1) / 5 = 0.8
    # G(2) = 0.8 + (0.9 * 0.2 - 1) / 5 = 0.636
    # G(3) = 0.636 + (0.9 * 0.364 - 1) / 5 = 0.50152
    h = Habituation()
    assert (h.G, h.t) == (1.0, 0)
    assert h.step(1) == pytest.approx(0.8)
    assert h.step(1) == pytest.approx(0.636)
    assert h.step(1) == pytest.approx(0.50152)
    assert h.t == 3
    assert h.history == pytest.approx((1.0, 0.8, 0.636, 0.50152))


def test_g_is_clipped_at_zero() -> None:
    # With S = 1, Eq. (10) is G(t) = g + (1 - g) 0.82^t with fixed point g = 1 - 1 / 0.9 < 0,
    # so unclipped G would go negative; it reaches the floor at stimulus 12.
    g = 1 - 1 / 0.9
    h = familiar(11)
    assert h.history == pytest.approx(tuple(g + (1 - g) * 0.82**t for t in range(12)), rel=1e-12)
    assert pytest.approx(0.0141193, abs=1e-7) == h.G
    assert h.step(1) == 0.0
    assert h.step(1) == 0.0


def test_saturation_first_holds_at_stimulus_16() -> None:
    sat = Saturation()
    h = Habituation()
    fired = []
    for t in range(1, 40):
        h.step(1)
        if sat.check(h.history):
            fired.append(t)
    assert fired[0] == 16
    assert fired == list(range(16, 40))  # and stays saturated while nothing changes
    # Why 16: G(16) = 0 < psi and |G(16) - G(11)| = 0.0141 < epsilon, while
    # |G(15) - G(10)| = 0.0416 is not; G dropped below psi already at stimulus 9.
    hist = h.history
    assert hist[9] < 0.1 and hist[8] > 0.1
    assert abs(hist[15] - hist[10]) > 0.02 > abs(hist[16] - hist[11])
    assert [sat.check(hist, t) for t in (5, 9, 15, 16)] == [False, False, False, True]


def test_saturation_needs_phi_stimuli_and_both_conditions() -> None:
    sat = Saturation()
    assert not sat([0.0, 0.0, 0.0, 0.0, 0.0])  # t = 4 < phi
    assert sat([0.0] * 6)
    assert not sat([0.5] * 6)  # stable but not below psi
    assert not sat([0.15, 0.0, 0.0, 0.0, 0.0, 0.05])  # below psi but still moving by 0.1
    with pytest.raises(IndexError):
        sat.check([1.0], 3)


def test_novel_stimuli_let_g_recover_toward_g0() -> None:
    h = familiar(20)
    assert h.G == 0.0
    values = [h.step(0) for _ in range(60)]
    assert values[0] == pytest.approx(0.18)  # 0 + 0.9 * (1 - 0) / 5
    assert all(b > a for a, b in zip(values, values[1:]))
    assert values[-1] == pytest.approx(1.0, abs=1e-4) and max(values) <= 1.0


def test_a_novel_stimulus_breaks_saturation() -> None:
    sat = Saturation()
    h = familiar(20)
    assert sat(h.history)
    h.step(0)
    assert not sat(h.history)


def test_reset_restores_g0_and_clears_the_history() -> None:
    h = familiar(20)
    h.reset()
    assert (h.G, h.t, h.history) == (1.0, 0, (1.0,))
    assert h.step(1) == pytest.approx(0.8)


@given(st.lists(st.floats(0.0, 1.0), max_size=200))
def test_g_stays_within_zero_and_g0(stimuli) -> None:
    h = Habituation(g0=1.0)
    for s in stimuli:
        assert 0.0 <= h.step(s) <= 1.0


def test_state_dict_round_trips_through_json() -> None:
    h = familiar(7)
    state = json.loads(json.dumps(h.state_dict()))
    back = Habituation()
    back.load_state_dict(state)
    assert back.history == h.history and back.t == 7 and back.G == h.G
    assert back.step(1) == h.step(1)


@pytest.mark.parametrize(
    "state,field",
    [
        ({}, "history: missing"),
        ({"history": []}, "history: List should have at least 1 item"),
        ({"history": "abc"}, "history: Input should be a valid list"),
        ({"history": [1.0, 2.0]}, r"history: holds values outside \[0, 1.0\]"),
        ({"history": [1.0, -0.5]}, r"history\[1\]: Input should be greater than or equal to 0"),
        ({"history": [1.0, float("nan")]}, r"history\[1\]: Input should be a finite number"),
        ({"history": [1.0, 0.8], "t": 5}, "t: is 5 but history holds 1 stimuli"),
        ({"history": [1.0, 0.8], "G": 0.5}, "G: differs from the last entry of history"),
        ({"history": [1.0, "0.8"]}, r"history\[1\]: Input should be a valid number"),
    ],
)
def test_load_state_dict_refuses_bad_state(state, field) -> None:
    with pytest.raises(ConfigError, match=field):
        Habituation().load_state_dict(state)


@pytest.mark.parametrize("bad", [{"tau": 0}, {"alpha": -1}, {"g0": float("inf")}])
def test_bad_habituation_parameters_are_refused(bad) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        Habituation(**bad)


def test_non_finite_stimulus_is_refused() -> None:
    with pytest.raises(ValueError, match="finite"):
        Habituation().step(float("nan"))
