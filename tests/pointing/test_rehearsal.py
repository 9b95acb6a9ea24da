"""Which reaching sample is rehearsed beside a pointing sample."""

from __future__ import annotations

import numpy as np

from pointing.run.experiment import rehearsal_index
from pointing.run.state import ReachSample


def _memory(points: list[tuple[float, float]]) -> list[ReachSample]:
    return [ReachSample.of(p, [0.0, 0.0]) for p in points]


def test_nearest_k_draws_only_among_the_k_nearest() -> None:
    memory = _memory([(0, 0), (100, 100), (10, 0), (400, 50), (0, 12), (300, 300)])
    rng = np.random.default_rng(0)
    picked = {rehearsal_index(memory, np.array([1.0, 1.0]), 3, rng) for _ in range(200)}
    assert picked == {0, 2, 4}


def test_without_k_or_a_place_any_sample_may_come() -> None:
    memory = _memory([(float(i), 0.0) for i in range(6)])
    rng = np.random.default_rng(1)
    assert {rehearsal_index(memory, None, 3, rng) for _ in range(300)} == set(range(6))
    assert {rehearsal_index(memory, np.array([0.0, 0.0]), 0, rng) for _ in range(300)} == set(range(6))


def test_k_larger_than_the_memory_uses_all_of_it() -> None:
    memory = _memory([(0, 0), (5, 5)])
    rng = np.random.default_rng(2)
    assert {rehearsal_index(memory, np.array([0.0, 0.0]), 10, rng) for _ in range(100)} == {0, 1}
