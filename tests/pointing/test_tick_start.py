"""The rule a checkpoint of a tick's start relies on: before a tick's last I/O, nothing but
`TICK_START_FIELDS` (and the generator) has changed; and what a resume that cannot restore
the world asks of the demonstrator."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

import pointing.run.runner
from hal.demonstrator import Placement
from pointing.learner.lcas import Stage
from pointing.run.directory import RunDirectory
from pointing.run.experiment import TICK_START_FIELDS, Experiment
from pointing.run.runner import Runner, TickStart
from pointing.run.state import PendingAction, PlacementInForce, RunState, StageRecord
from pointing.setup.config import load
from tests.pointing.run_helpers import FAST_ARM, short_config


def _learned(experiment: Experiment) -> dict[str, Any]:
    """Everything a tick may change only after its last I/O."""
    state = experiment.state.to_json()
    for name in TICK_START_FIELDS:
        state.pop(name, None)
    learner = experiment.learner
    return {"state": state, "habituation": learner.habituation.state_dict(), "policy": learner.policy.state_dict(),
            # bytes, not lists: the same equality, bit for bit, at a fraction of the cost per I/O call
            "map": {k: (v.dtype.str, v.shape, v.tobytes()) for k, v in learner.sensorimotor.to_arrays().items()}}


@pytest.mark.slow
def test_no_tick_changes_what_it_learned_before_its_last_io(tmp_path, monkeypatch):
    """The short run on the sim, every I/O of every tick checked: when the arm, the camera or
    the demonstrator is called, the run is still as the tick found it (TICK_START_FIELDS
    aside), so a fault there leaves a run that the tick's start describes."""
    current: dict[str, Any] = {}
    checked = {"calls": 0, "ticks": 0}
    tick = Experiment.tick

    def recorded_tick(self: Experiment) -> bool:
        current.update(experiment=self, start=_learned(self))
        checked["ticks"] += 1
        try:
            return tick(self)
        finally:
            current.clear()

    def checking(call):
        def io(*args, **kwargs):
            if current:  # inside a tick (checkpoints and activation come between ticks)
                assert _learned(current["experiment"]) == current["start"], f"{call.__name__} after learning"
                checked["calls"] += 1
            return call(*args, **kwargs)
        io.__name__ = call.__name__
        return io

    open_robot = pointing.run.runner.open_robot

    def watched(*args, **kwargs):
        robot = open_robot(*args, **kwargs)
        for device, names in ((robot.arm, ("move_to", "read", "command")),
                              (robot.camera, ("read", "read_latest", "read_latest_coloured")),
                              (robot.demonstrator, ("place", "watch"))):
            for name in names:
                setattr(device, name, checking(getattr(device, name)))
        return robot

    monkeypatch.setattr(Experiment, "tick", recorded_tick)
    monkeypatch.setattr(pointing.run.runner, "open_robot", watched)
    # the defaults' learning (the refining passes too) on the quick run's arm: how often the
    # arm's cycle turns does not change what a tick does between its I/O
    config = load(short_config(tmp_path, FAST_ARM))
    outcome = Runner(config, RunDirectory(tmp_path / "run")).start()
    assert outcome.metrics["finished"] and outcome.metrics["pointing"]["episodes"] == 2
    # (a look is one camera call: read_latest no longer goes through read)
    assert checked["ticks"] > 200 and checked["calls"] > 2 * checked["ticks"]


# --- putting the world back where no snapshot can ------------------------------------------------


class Asked:
    """A demonstrator that notes what it is asked."""

    def __init__(self) -> None:
        self.asked: list[tuple[str, Any]] = []

    def place(self, placement: Placement) -> None:
        self.asked.append(("place", placement))

    def watch(self, state: Any) -> bool:
        return False

    def note(self) -> dict[str, Any]:
        return {"n": len(self.asked)}

    def place_again(self, placement: Placement, *, handed_over: bool, note: Any, seen_px: Any = None) -> None:
        self.asked.append(("again", (placement, handed_over, note, seen_px)))


def _experiment(state: RunState) -> tuple[Experiment, Asked, list[tuple[str, dict]]]:
    demonstrator = Asked()
    limits = [SimpleNamespace(lower=math.radians(30), upper=math.radians(110))] * 2
    robot = SimpleNamespace(arm=SimpleNamespace(limits=limits), demonstrator=demonstrator)
    log: list[tuple[str, dict]] = []
    experiment = Experiment(robot, None, None, None, state, np.random.default_rng(0),  # type: ignore[arg-type]
                            log=lambda kind, data: log.append((kind, data)))
    return experiment, demonstrator, log


def _staged(stage: Stage, **fields: Any) -> RunState:
    return RunState(stage=stage.value, stages=[StageRecord(stage.value, 0)], **fields)


def test_the_placement_in_force_is_made_again_with_its_note_and_where_the_object_was_seen():
    record = PlacementInForce(Placement.OUT_OF_REACH, False, {"xy": [0.3, 0.1]})
    experiment, person, log = _experiment(_staged(Stage.C_ATTEMPT, in_force=record, target_px=[400.0, 80.0]))
    assert experiment.put_back_the_world() == record
    assert person.asked == [("again", (Placement.OUT_OF_REACH, False, {"xy": [0.3, 0.1]}, [400.0, 80.0]))]
    assert log == [("placed_again", {"placement": "out_of_reach", "handed_over": False, "recorded": True})]
    assert experiment.state.in_force == PlacementInForce(Placement.OUT_OF_REACH, False, {"n": 1})


def test_an_object_handed_over_is_handed_over_again_without_a_seen_position():
    record = PlacementInForce(Placement.OUT_OF_REACH, True, None)
    experiment, person, _ = _experiment(_staged(Stage.E_INTERACTION, in_force=record, target_px=[400.0, 80.0]))
    experiment.put_back_the_world()
    assert person.asked == [("again", (Placement.OUT_OF_REACH, True, None, None))]


@pytest.mark.parametrize(("stage", "placement", "handed_over"), [
    (Stage.B_REACH, Placement.IN_REACH, False), (Stage.C_ATTEMPT, Placement.OUT_OF_REACH, False),
    (Stage.D_RANDOM, Placement.OUT_OF_REACH, False), (Stage.E_INTERACTION, Placement.OUT_OF_REACH, True)])
def test_a_state_that_did_not_record_the_placement_gets_its_stages_own(stage, placement, handed_over):
    experiment, person, log = _experiment(_staged(stage))
    experiment.put_back_the_world()
    assert person.asked == [("again", (placement, handed_over, None, None))]
    assert log[0][1]["recorded"] is False


@pytest.mark.parametrize("state", [
    _staged(Stage.A_BABBLING),  # nothing placed yet
    _staged(Stage.B_REACH, pending=[PendingAction.PLACE_IN_REACH]),  # a new placement is owed anyway
    _staged(Stage.C_ATTEMPT, pending=[PendingAction.GO_TO_REST, PendingAction.PLACE_OUT_OF_REACH]),
    _staged(Stage.C_ATTEMPT, finished=True, pending=[PendingAction.GO_TO_REST]),
], ids=["babbling", "placement-owed", "rest-then-placement-owed", "finished"])
def test_nothing_is_asked_when_nothing_is_in_force_or_a_placement_is_owed(state):
    experiment, person, log = _experiment(state)
    assert experiment.put_back_the_world() is None
    assert person.asked == [] and log == []


def test_a_tick_start_gives_the_state_as_the_tick_found_it_or_none_once_the_tick_has_learned():
    live = RunState(tick=7, iteration=30, pending=[PendingAction.PLACE_IN_REACH], rest_px=[1.0, 2.0])
    start = TickStart(TickStart.counters_of(live), {"pending": [PendingAction.PLACE_IN_REACH], "rest_px": None,
                                                    "in_force": None}, {}, None, None, 0)
    live.pending.pop(0)  # the debt was paid, then the device failed
    live.in_force = PlacementInForce(Placement.IN_REACH, False, None)
    kept = start.state(live)
    assert kept is not None and kept is not live
    assert kept.pending == [PendingAction.PLACE_IN_REACH] and kept.rest_px is None and kept.in_force is None
    assert live.pending == [] and kept.tick == 7 and kept.iteration == 30
    live.iteration += 1  # the tick learned before its last I/O: no tick start describes that run
    assert start.state(live) is None
