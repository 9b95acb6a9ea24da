"""Which replayed hand-eye samples may grow the map, and when a pointing pattern is kept:
the Experiment's own methods on the default learner, with no world behind them."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from hal.spec import JointLimits
from pointing.learner.lcas import Stage
from pointing.run.experiment import Experiment
from pointing.run.state import ReachSample, RunState, StageRecord
from pointing.setup.build_learner import build_learner, learner_params
from pointing.setup.config import Config

LIMITS = (JointLimits(0.5, 1.9), JointLimits(1.0, 3.1))


def _experiment(state: RunState, **params: Any) -> tuple[Experiment, list[bool]]:
    """An Experiment whose map records the `grow` flag of every sample it is trained on."""
    config = Config()
    learner = build_learner(config, (0.0, 0.0, 640.0, 480.0))
    grows: list[bool] = []
    fit = learner.sensorimotor.partial_fit

    def recorded(x, y, **options):
        grows.append(bool(options.get("grow", True)))
        return fit(x, y, **options)

    learner.sensorimotor.partial_fit = recorded  # type: ignore[method-assign]
    base = learner_params(config, (320.0, 470.0))
    robot = SimpleNamespace(arm=SimpleNamespace(limits=LIMITS))
    experiment = Experiment(robot, None, learner, dataclasses.replace(base, **params), state,  # type: ignore[arg-type]
                            np.random.default_rng(0))
    return experiment, grows


def _samples(n: int, start: int = 0) -> list[ReachSample]:
    return [ReachSample.of([100.0 + 30 * i, 200.0 + 7 * i], [0.6 + 0.1 * i, 1.2 + 0.15 * i])
            for i in range(start, start + n)]


def test_new_samples_only_the_samples_no_replay_had_may_grow_and_only_in_the_first_pass() -> None:
    state = RunState(reach_memory=_samples(5))
    experiment, grows = _experiment(state, reach_replay_passes=2, reach_refine_passes=1,
                                    reach_replay_growth="new_samples")
    experiment._consolidate_reaching()
    assert grows == [True] * 5 + [False] * 10 and state.reach_replayed == 5
    state.reach_memory.extend(_samples(3, start=5))
    grows.clear()
    experiment._consolidate_reaching()
    assert sum(grows[:8]) == 3 and not any(grows[8:]) and len(grows) == 24 and state.reach_replayed == 8
    assert state.to_json()["reach_replayed"] == 8
    assert "reach_replayed" not in RunState().to_json()  # a state no replay touched reads as before


def test_first_pass_every_sample_may_grow_in_the_first_pass_of_every_replay() -> None:
    state = RunState(reach_memory=_samples(5), reach_replayed=5)
    experiment, grows = _experiment(state, reach_replay_passes=2, reach_refine_passes=0,
                                    reach_replay_growth="first_pass")
    experiment._consolidate_reaching()
    assert grows == [True] * 5 + [False] * 5


@pytest.mark.parametrize(("keep", "captured", "kept"), [
    ("captured", False, 0), ("captured", True, 1), ("reacted", False, 1), ("reacted", True, 1),
])
def test_a_pattern_is_kept_on_the_capture_or_on_the_reaction(keep: str, captured: bool, kept: int) -> None:
    state = RunState(stage=Stage.E_INTERACTION.value, stages=[StageRecord(Stage.E_INTERACTION.value, 0)],
                     reach_memory=_samples(4), target_px=[300.0, 40.0], reacted_joints=[1.2, 3.1],
                     reacted_hand_px=[310.0, 120.0], episode=3)
    experiment, grows = _experiment(state, keep_pattern=keep, episodes=30, replay_passes=1)
    experiment._close_interaction(captured=captured)
    assert len(state.memory) == kept and state.episode_success == [captured]
    assert state.episode == 4 and state.stage == Stage.C_ATTEMPT.value
    assert grows[:1] == [True] * kept  # the kept pattern, once, may grow a unit


@pytest.mark.parametrize(("applies", "straight"), [("all", "stored"), ("patterns", "stored"), ("elbow", "stored"),
                                                   ("hand_eye_elbow", "stored"), ("hand_eye_elbow", "band_end")])
def test_the_limits_censor_every_sample_or_only_the_pointing_patterns_or_only_the_elbow(applies: str,
                                                                                        straight: str) -> None:
    state = RunState(stage=Stage.E_INTERACTION.value, stages=[StageRecord(Stage.E_INTERACTION.value, 0)],
                     reach_memory=_samples(4), target_px=[300.0, 40.0], reacted_joints=[1.2, 3.1],
                     reacted_hand_px=[310.0, 120.0], episode=3)
    experiment, _ = _experiment(state, at_limit_applies=applies, keep_pattern="reacted", episodes=30,
                                replay_passes=1, rehearsal_per_pattern=1, line_samples=1, straight_elbow=straight)
    bands: list[float] = []
    limits: list[Any] = []
    ends: list[Any] = []
    fit = experiment.learner.sensorimotor.partial_fit

    def recorded(x, y, **options):
        bands.append(options["at_limit"])
        limits.append(options["limits"])
        ends.append(options["band_end"])
        return fit(x, y, **options)

    experiment.learner.sensorimotor.partial_fit = recorded  # type: ignore[method-assign]
    experiment._close_interaction(captured=True)
    band = experiment.params.at_limit
    assert band > 0.0
    # The pattern, a hand-eye sample rehearsed, the pattern on its pointing line, another rehearsed.
    rehearsed = 0.0 if applies == "patterns" else band
    assert bands == [band, rehearsed, band, rehearsed]
    elbow = ((False, False), (False, True))
    pattern_limits = elbow if applies == "elbow" else None
    rehearsed_limits = elbow if applies in ("elbow", "hand_eye_elbow") else None
    assert limits == [pattern_limits, rehearsed_limits] * 2
    # Only a pose the demonstrator accepted trains its straight elbow to the band's end.
    assert ends == [elbow if straight == "band_end" else None, None] * 2


@pytest.mark.parametrize(("until", "window", "grown"), [
    ("passes", (0.0, 0.0), [True, False]),  # the fixed count, whatever the map does
    ("window", (10.0, 10.0), [True, False]),  # within the window after the fixed count: no more
    ("window", (-1.0, -1.0), [True] + [False] * 4),  # a window no map meets: up to the bound
    ("window_grow", (-1.0, -1.0), [True, False] + [True] * 3),  # outside it, put to the growth tests
])
def test_the_pointing_memory_is_replayed_until_within_the_window_or_the_bound(
        until: str, window: tuple[float, float], grown: list[bool]) -> None:
    state = RunState(stage=Stage.E_INTERACTION.value, stages=[StageRecord(Stage.E_INTERACTION.value, 0)],
                     reach_memory=_samples(4), target_px=[300.0, 40.0], reacted_joints=[1.2, 2.6],
                     reacted_hand_px=[310.0, 120.0], episode=3)
    experiment, grows = _experiment(state, keep_pattern="reacted", episodes=30, replay_passes=2,
                                    replay_until=until, replay_max_passes=5, replay_window=window,
                                    rehearsal_per_pattern=0, line_samples=0)
    experiment._close_interaction(captured=True)
    assert grows == grown  # one sample a pass: whether it may grow
