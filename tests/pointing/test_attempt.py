"""Attempt module: state binning, joint-step actions, Boltzmann selection, Eq. (1)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal.config_schema import ConfigError
from pointing.learner.attempt import AttemptPolicy, boltzmann

LIMITS = ((math.radians(30), math.radians(110)), (math.radians(60), math.radians(180)))


def at_angle(deg: float, radius: float = 100.0) -> np.ndarray:
    return radius * np.array([math.cos(math.radians(deg)), math.sin(math.radians(deg))])


# --- states --------------------------------------------------------------------------------------


def test_there_are_40_states() -> None:
    policy = AttemptPolicy()
    assert (policy.sectors, policy.n_rings, policy.n_states) == (8, 5, 40)
    assert policy.q.shape == (40, 4) and np.all(policy.q == 0.0)


@pytest.mark.parametrize(
    "offset,sector",
    [
        ((1, 0), 0), ((1, 1), 1), ((0, 1), 2), ((-1, 1), 3), ((-1, 0), 4),
        ((-1, -0.0), 4), ((-1, -1), 5), ((0, -1), 6), ((1, -1), 7), ((0, 0), 0),
    ],
)
def test_axes_and_diagonals_are_mid_sector(offset, sector) -> None:
    assert AttemptPolicy().sector_of(np.array(offset, dtype=float)) == sector


@pytest.mark.parametrize("k", range(8))
def test_sector_boundaries_are_half_open(k) -> None:
    # Sector k covers [45k - 22.5, 45k + 22.5) degrees from image +x toward image +y.
    policy = AttemptPolicy()
    lower = 45.0 * k - 22.5
    assert policy.sector_of(at_angle(lower + 1e-7)) == k
    assert policy.sector_of(at_angle(lower - 1e-7)) == (k - 1) % 8
    assert policy.sector_of(at_angle(45.0 * k + 22.5 - 1e-7)) == k


@pytest.mark.parametrize(
    "distance,ring",
    [
        (0, 0), (9.999, 0), (10, 1), (39.999, 1), (40, 2), (79.99, 2),
        (80, 3), (159.99, 3), (160, 4), (319.99, 4), (320, 4), (5000, 4),
    ],
)
def test_ring_edges_are_upper_bounds_and_the_last_ring_is_open(distance, ring) -> None:
    assert AttemptPolicy().ring_of(distance) == ring


def test_state_index_is_sector_major() -> None:
    policy = AttemptPolicy()
    target = np.array([300.0, 200.0])
    assert policy.state_of(target + [50, 0], target) == 0 * 5 + 2  # right, ring [40, 80)
    assert policy.state_of(target + [0, 200], target) == 2 * 5 + 4  # below, far
    assert policy.state_of(target + [-5, -5], target) == 5 * 5 + 0  # up-left, coverable
    assert policy.state_of(target + [0, -10], target) == 6 * 5 + 1  # above, exactly 10 px


def test_reward_is_inverse_distance_floored_at_one_pixel() -> None:
    assert AttemptPolicy.reward([3, 4], [0, 0]) == pytest.approx(0.2)
    assert AttemptPolicy.reward([0.5, 0], [0, 0]) == 1.0
    assert AttemptPolicy.reward([7, 7], [7, 7]) == 1.0


# --- actions -------------------------------------------------------------------------------------


def test_actions_step_one_joint_by_step_deg() -> None:
    policy = AttemptPolicy()
    q = np.radians([70.0, 120.0])
    expected = [[75, 120], [65, 120], [70, 125], [70, 115]]
    for action, deg in enumerate(expected):
        np.testing.assert_allclose(np.degrees(policy.apply(q, action, LIMITS)), deg)
    np.testing.assert_array_equal(q, np.radians([70.0, 120.0]))  # input untouched


def test_actions_clamp_at_the_limits() -> None:
    policy = AttemptPolicy()
    np.testing.assert_allclose(np.degrees(policy.apply(np.radians([108.0, 120.0]), 0, LIMITS)), [110, 120])
    np.testing.assert_allclose(np.degrees(policy.apply(np.radians([32.0, 120.0]), 1, LIMITS)), [30, 120])
    np.testing.assert_allclose(np.degrees(policy.apply(np.radians([70.0, 180.0]), 2, LIMITS)), [70, 180])
    np.testing.assert_allclose(np.degrees(policy.apply(np.radians([70.0, 61.0]), 3, LIMITS)), [70, 60])
    with pytest.raises(ValueError, match="action"):
        policy.apply(np.radians([70.0, 120.0]), 4, LIMITS)


# --- Boltzmann -----------------------------------------------------------------------------------


def test_low_temperature_is_greedy_and_splits_ties() -> None:
    policy = AttemptPolicy()
    policy.q[3] = [0.1, 0.5, 0.2, 0.3]
    p = policy.probabilities(3)  # the starting temperature is t_low = 1e-3
    assert policy.temperature == 1e-3
    assert p[1] == pytest.approx(1.0) and p.sum() == pytest.approx(1.0)
    assert p[3] == pytest.approx(math.exp(-0.2 / 1e-3), abs=1e-80)
    policy.q[3] = [0.5, 0.1, 0.5, 0.2]
    np.testing.assert_allclose(policy.probabilities(3), [0.5, 0.0, 0.5, 0.0], atol=1e-40)


def test_high_temperature_is_near_uniform() -> None:
    policy = AttemptPolicy()
    policy.q[3] = [0.1, 0.5, 0.2, 0.3]
    policy.raise_temperature()
    assert policy.temperature == 100.0
    p = policy.probabilities(3)
    np.testing.assert_allclose(p, 0.25, atol=1e-3)
    z = np.exp(np.array([0.1, 0.5, 0.2, 0.3]) / 100)
    np.testing.assert_allclose(p, z / z.sum(), rtol=1e-12)  # Eq. (2) itself
    policy.lower_temperature()
    assert policy.temperature == 1e-3


def test_choose_follows_the_probabilities() -> None:
    policy = AttemptPolicy()
    policy.q[0] = [0.0, 0.0, 0.9, 0.0]
    rng = np.random.default_rng(0)
    assert {policy.choose(0, None, rng) for _ in range(200)} == {2}
    counts = np.bincount([policy.choose(0, 100.0, rng) for _ in range(8000)], minlength=4)
    np.testing.assert_allclose(counts / 8000, 0.25, atol=0.025)


@given(
    st.lists(st.floats(-1e300, 1e300, allow_nan=False), min_size=1, max_size=8),
    st.floats(1e-9, 1e9),
)
def test_probabilities_are_finite_and_sum_to_one(row, temperature) -> None:
    p = boltzmann(np.array(row), temperature)
    assert np.all(np.isfinite(p)) and np.all(p >= 0)
    assert p.sum() == pytest.approx(1.0)
    assert p[int(np.argmax(row))] == p.max()


@pytest.mark.parametrize("t", [0.0, -1.0, math.inf, math.nan])
def test_bad_temperature_is_refused(t) -> None:
    with pytest.raises(ValueError, match="temperature"):
        AttemptPolicy().probabilities(0, t)


# --- Q-learning ----------------------------------------------------------------------------------


def test_q_update_matches_eq_1_by_hand() -> None:
    policy = AttemptPolicy()
    policy.q[7, 2] = 0.2
    policy.q[12] = [0.1, 0.4, -0.3, 0.0]
    # (1 - 0.9) * 0.2 + 0.9 * (0.5 + 0.1 * 0.4) = 0.02 + 0.486 = 0.506
    assert policy.update(7, 2, 0.5, 12) == pytest.approx(0.506)
    assert policy.q[7, 2] == pytest.approx(0.506)
    # a second update from the same start: 0.1 * 0.506 + 0.9 * (0.25 + 0.1 * 0.4) = 0.3116
    assert policy.update(7, 2, 0.25, 12) == pytest.approx(0.3116)
    others = np.delete(policy.q.ravel(), [7 * 4 + 2])
    assert np.count_nonzero(others) == 3  # only row 12's crafted values besides


def test_q_update_into_the_same_state() -> None:
    policy = AttemptPolicy()
    policy.q[4] = [0.0, 1.0, 0.0, 0.0]
    # the max is read before the write: 0.1 * 1 + 0.9 * (0.2 + 0.1 * 1) = 0.37
    assert policy.update(4, 1, 0.2, 4) == pytest.approx(0.37)


# --- checkpoints ---------------------------------------------------------------------------------


def test_state_dict_round_trips_through_json() -> None:
    policy = AttemptPolicy()
    rng = np.random.default_rng(1)
    policy.q[:] = rng.normal(size=policy.q.shape)
    policy.raise_temperature()
    back = AttemptPolicy()
    back.load_state_dict(json.loads(json.dumps(policy.state_dict())))
    np.testing.assert_array_equal(back.q, policy.q)
    assert back.temperature == 100.0


@pytest.mark.parametrize(
    "state,field",
    [
        ({"temperature": 1.0}, "q: missing"),
        ({"q": [[0.0] * 4] * 40}, "temperature: missing"),
        ({"q": [[0.0] * 4] * 39, "temperature": 1.0}, r"q: has shape \(39, 4\), expected \(40, 4\)"),
        ({"q": [[0.0] * 4] * 39 + [[0.0] * 3], "temperature": 1.0}, "q: has rows of different lengths"),
        ({"q": [[math.nan] * 4] * 40, "temperature": 1.0}, r"q\[0\]\[0\]: Input should be a finite number"),
        ({"q": "table", "temperature": 1.0}, "q: Input should be a valid list"),
        ({"q": [[0.0] * 4] * 40, "temperature": 0.0}, "temperature: Input should be greater than 0"),
        ({"q": [[0.0] * 4] * 40, "temperature": "hot"}, "temperature: Input should be a valid number"),
        ({"q": [[0.0] * 4] * 40, "temperature": 1.0, "T": 2.0}, "T: not part of the format"),
    ],
)
def test_load_state_dict_refuses_bad_state(state, field) -> None:
    with pytest.raises(ConfigError, match=field):
        AttemptPolicy().load_state_dict(state)


@pytest.mark.parametrize(
    "bad",
    [
        {"ring_edges_px": (10, 5)}, {"ring_edges_px": ()}, {"sectors": 0},
        {"eta": 0.0}, {"gamma": 1.0}, {"step_rad": -5},
    ],
)
def test_bad_parameters_are_refused(bad) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        AttemptPolicy(**bad)


# --- where the paper is silent: optimistic start, executable actions (departure 6) ------------


def straight_at(j1_deg: float) -> np.ndarray:
    return np.radians([j1_deg, 180.0])


def test_an_action_a_limit_clamps_to_no_motion_is_not_executable() -> None:
    policy = AttemptPolicy(executable_only=True)
    # J2 at its upper limit, and read a hair past it, as an encoder does: +J2 cannot move.
    for j2 in (180.0, 180.0003, 179.999):
        assert policy.executable(np.radians([70.0, j2]), LIMITS).tolist() == [True, True, False, True]
    # a partial step still moves: J2 at 178 deg may go to 180
    assert policy.executable(np.radians([70.0, 178.0]), LIMITS).all()
    # J1 at its lower limit, J2 at its lower one
    assert policy.executable(np.radians([30.0, 60.0]), LIMITS).tolist() == [True, False, True, False]
    # the old reading: every action may be chosen
    assert AttemptPolicy().executable(straight_at(70.0), LIMITS).all()


def test_no_identical_pose_is_repeated_at_the_elbow_limit() -> None:
    # A state whose best value is +J2, met with the elbow straight: the old reading chooses
    # +J2 and the arm stays where it is; the executable reading never does, at any temperature.
    here = straight_at(70.0)

    def repeats(executable_only: bool, temperature: float) -> int:
        policy = AttemptPolicy(executable_only=executable_only)
        policy.q[3] = [0.0, 0.0, 0.5, 0.0]
        rng = np.random.default_rng(0)
        moves = [policy.apply(here, policy.choose(3, temperature, rng, policy.executable(here, LIMITS)), LIMITS)
                 for _ in range(200)]
        return sum(bool(np.array_equal(move, here)) for move in moves)

    assert repeats(False, 1e-3) == 200
    assert 20 < repeats(False, 100.0) < 80  # about one in four
    assert repeats(True, 1e-3) == repeats(True, 100.0) == 0


def test_optimistic_start_tries_plus_j2_where_zero_keeps_the_first_move() -> None:
    # At the low temperature, with the elbow short of straight: the J1 move tried first is
    # paid 1/d > 0. From zero it is chosen for ever; from the optimistic start every other
    # action of the state, +J2 among them, is tried before any is chosen twice.
    rng = np.random.default_rng(1)
    here = np.radians([70.0, 172.0])
    for q_initial, expect_plus_j2 in ((0.0, False), (1.0, True)):
        policy = AttemptPolicy(q_initial=q_initial, executable_only=True)
        policy.update(5, 0, 1 / 120, 5, policy.executable(here, LIMITS))  # +J1 was tried, paid 1/120 px
        chosen = [policy.choose(5, None, rng, policy.executable(here, LIMITS)) for _ in range(20)]
        assert (2 in chosen) == expect_plus_j2
        if q_initial:
            tried = set()
            for _ in range(3):
                a = policy.choose(5, None, rng, policy.executable(here, LIMITS))
                assert a not in tried and a != 0
                tried.add(a)
                policy.update(5, a, 1 / 150, 5, policy.executable(here, LIMITS))


def test_successor_max_leaves_out_what_cannot_be_executed_there() -> None:
    policy = AttemptPolicy(q_initial=1.0, executable_only=True)
    allowed = policy.executable(straight_at(70.0), LIMITS)
    policy.q[9] = [0.2, 0.1, 1.0, 0.3]  # +J2 untried there, but the elbow is straight
    # 0.1 * 1.0 + 0.9 * (0.01 + 0.1 * 0.3) = 0.136
    assert policy.update(4, 0, 0.01, 9, allowed) == pytest.approx(0.136)


def test_no_allowed_action_is_refused() -> None:
    with pytest.raises(ValueError, match="no action allowed"):
        AttemptPolicy().probabilities(0, 1.0, np.zeros(4, dtype=bool))
