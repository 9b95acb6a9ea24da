"""What a tick learned, as the `/learner` topic holds it: built the same way when a session
is recorded and when it is replayed, so the replay can say at which tick they part."""

from __future__ import annotations

import dataclasses
from typing import Any

from pointing.record.codec import without_nulls
from pointing.run.experiment import Experiment


class LearnerTrace:
    """Call `start` before a tick and `after` once it ran."""

    def __init__(self) -> None:
        self._tick = 0
        self._stimuli = 0
        self._patterns = 0

    def start(self, experiment: Experiment) -> None:
        state = experiment.state
        self._tick, self._stimuli, self._patterns = state.tick, len(state.excitation), len(state.memory)

    def after(self, experiment: Experiment) -> dict[str, Any]:
        state, learner = experiment.state, experiment.learner
        new = state.excitation[self._stimuli:]
        last = new[-1] if new else None
        return without_nulls({
            "tick": self._tick,  # the tick that ran (its calls carry this tick too)
            "stage": state.stage,
            "iteration": state.iteration,
            "stimulus": state.stimulus,
            "episode": state.episode,
            "attempts": state.attempts,
            "G": float(learner.habituation.G),
            "S": None if last is None else float(last["S"]),
            "saturated": None if last is None else bool(last["saturated"]),
            "neurons": int(learner.sensorimotor.n_units),
            "erms": float(state.erms[-1]) if state.erms else None,
            "temperature": float(learner.policy.temperature),
            "patterns": [dataclasses.asdict(p) for p in state.memory[self._patterns:]],
        })
