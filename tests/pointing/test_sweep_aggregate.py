"""A sweep's statistics against hand computations, and the targets a run is judged by."""

from __future__ import annotations

import math

import pytest

from pointing.sweep import targets
from pointing.sweep.aggregate import aggregate, bootstrap_ci, describe


def test_mean_std_min_max_are_the_hand_computed_ones():
    s = describe([1.0, 2.0, 3.0, 4.0, 10.0])
    # mean 20 / 5 = 4; squared deviations 9 + 4 + 1 + 0 + 36 = 50, over n - 1 = 4
    assert s["n"] == 5 and s["mean"] == 4.0 and s["min"] == 1.0 and s["max"] == 10.0
    assert s["std"] == pytest.approx(math.sqrt(50 / 4), rel=1e-12)
    low, high = s["ci95"]
    assert 1.0 <= low < 4.0 < high <= 10.0


def test_one_run_has_no_spread_and_no_runs_have_nothing():
    one = describe([0.97])
    assert one["std"] is None and one["ci95"] == [0.97, 0.97] and one["mean"] == 0.97
    assert describe([]) == {"n": 0, "mean": None, "std": None, "min": None, "max": None, "ci95": None}


def test_the_bootstrap_is_deterministic_for_a_seed_and_depends_on_it():
    values = [0.91, 0.99, 0.95, 0.97, 0.93, 1.0, 0.88, 0.96]
    assert bootstrap_ci(values, seed=3) == bootstrap_ci(values, seed=3)
    # (10,000 resample means of 8 values sit on a lattice of sums / 8, so both seeds find the
    # same percentiles there; a few resamples show that the seed is used)
    assert bootstrap_ci(values, seed=3, resamples=50) != bootstrap_ci(values, seed=4, resamples=50)
    low, high = bootstrap_ci(values)
    mean = sum(values) / len(values)
    assert low < mean < high
    # the percentile interval of the mean is narrower than the data's own range
    assert min(values) < low and high < max(values)
    wider_low, wider_high = bootstrap_ci(values, confidence=0.99)
    assert wider_low <= low and high <= wider_high


def fake_metrics(reach_rate: float, pointing_rate: float, neurons_at_end: int) -> dict:
    """A run's metrics.json, in the parts the measures are read from."""
    return {
        "mran": {"neurons": [min(1 + i // 20, neurons_at_end) for i in range(300)], "erms": [0.1] * 300,
                 "neurons_at_reaching_end": neurons_at_end, "neurons_final": neurons_at_end + 5},
        "stages": [{"name": "b_reach_in_range", "start_iteration": 0, "end_iteration": 10, "stimuli": 17}],
        "pointing": {"q_moves": {"rate": 0.5}},
        "evaluation": {"reach_error_px": {"mean": 2.0, "p95": 6.0}, "reach_success_rate": reach_rate,
                       "pointing_success_rate": pointing_rate,
                       "pointing_angle_error_deg": {"mean": 0.8, "p95": 1.8}},
    }


def test_measures_are_read_through_paper_check():
    m = targets.measures(fake_metrics(0.96, 0.99, 18))
    assert set(m) == set(targets.MEASURES)
    assert m["reach_success_rate"] == 0.96 and m["pointing_angle_error_deg.p95"] == 1.8
    assert m["neurons_at_reaching_end"] == 18 and m["stage_b_stimuli"] == 17 and m["neurons_final"] == 23
    assert m["share_of_reaching_neurons_by_250"] == round(13 / 18, 3)
    assert m["neurons_added_by_10_episodes"] is None and m["q_moves_straight_rate"] == 0.5


def test_target_shares_count_finished_runs_and_a_missing_value_misses():
    runs = [{"measures": targets.measures(fake_metrics(rate, point, neurons))}
            for rate, point, neurons in [(0.96, 0.99, 18), (0.94, 0.92, 27), (0.95, 0.85, 14)]]
    runs.append({"measures": None})  # a failed run
    a = aggregate(runs)
    assert (a["runs"], a["finished"], a["failed"]) == (4, 3, 1)
    assert a["targets"]["reach_success_rate"] == {"source": "ours", "target": "≥ 0.95", "met": 2, "of": 3,
                                                  "share": 2 / 3}
    assert a["targets"]["pointing_success_rate"]["met"] == 2
    assert a["targets"]["neurons_at_reaching_end"]["target"] == "20 ± 6"
    assert a["targets"]["neurons_at_reaching_end"]["met"] == 2  # 27 is outside [14, 26]
    assert a["targets"]["neurons_added_by_10_episodes"]["met"] == 0  # no run has ten episodes
    assert a["measures"]["reach_success_rate"]["mean"] == pytest.approx((0.96 + 0.94 + 0.95) / 3)
    assert a["measures"]["neurons_added_by_10_episodes"]["n"] == 0


def test_every_target_judges_a_measure_the_sweep_takes():
    assert {t.measure for t in targets.TARGETS} <= set(targets.MEASURES)
    assert {t.source for t in targets.TARGETS} == {"paper", "ours"}
    assert targets.Target("x", "ours", high=5).met(5.0) and not targets.Target("x", "ours", high=5).met(None)
