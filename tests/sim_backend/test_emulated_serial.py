"""The `serial-emu` backend: DynamixelArm over a pty to emulated servos that are the sim arm."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hal.config_schema import ConfigError
from pointing.setup.config import load
from tests.pointing.run_helpers import move_and_compare_with_the_sim, open_backend_named

MIXED = ["XM540-W270", "XM540-W270", "XL430-W250", "XC430-W150", "XL330-M288", "XH430-W350"]
# The shortest run that still goes through bring-up, babbling, an episode and the evaluation.
TINY_RUN = f"""\
[learner]
episodes = 1
max_stimuli_per_stage = 16
[evaluation]
reach_targets = 1
point_targets = 1
[record]
figures = false
[sim.dynamixel]
models = {json.dumps(MIXED)}
"""


def _robot(overrides=None):
    return open_backend_named("serial-emu", overrides)


def test_goals_on_the_wire_move_the_physics_and_present_follows():
    with _robot() as robot:
        emulator = move_and_compare_with_the_sim(robot, [50.0, 140.0], atol_deg=0.1)
        assert {r.id for r in emulator.goal_log} == {1, 2, 3, 4, 5, 6}


def test_five_percent_dropped_replies_are_retried_not_fatal():
    with _robot({"sim": {"dynamixel": {"drop_p": 0.05, "fault_seed": 3, "timeout_s": 0.02}}}) as robot:
        robot.arm.configure()
        robot.arm.activate()
        for goal_deg in ([40.0, 100.0], [100.0, 170.0], [70.0, 120.0]):
            robot.arm.move_to(np.radians(goal_deg))
        dynamixel = robot.lab_arm
        assert robot.emulator.faults.injected["dropped"] > 0
        assert dynamixel.stats.retries > 0 and dynamixel.counters.device_faults == 0
        # a sync read whose retries all lost one of six replies was recovered by single reads
        assert dynamixel.counters.sync_read_fallbacks == dynamixel.stats.failures




def test_the_experiment_runs_on_a_mixed_chain_the_arm_reading_each_model_at_ping(tmp_path):
    from pointing.run.directory import RunDirectory
    from pointing.run.runner import Runner

    config = tmp_path / "mixed.toml"
    config.write_text(TINY_RUN)
    m = Runner(load(config, {"backend": "serial-emu"}), RunDirectory(tmp_path / "run")).start().metrics
    assert m["backend"] == "serial-emu" and m["finished"] is True
    assert m["line_faults"]["dynamixel"]["device_faults"] == 0
    events = [json.loads(line) for line in (tmp_path / "run" / "events.jsonl").read_text().splitlines()]
    (devices,) = [e for e in events if e["kind"] == "devices"]
    assert devices["identity"]["arm"] == "dynamixel " + ",".join(MIXED)
    assert devices["identity"]["arm.models"] == "1120,1120,1060,1070,1200,1000"


def test_an_unknown_model_name_is_refused_in_one_line_with_the_closest_and_the_allowed():
    with pytest.raises(ConfigError) as caught:
        load(None, {"backend": "serial-emu", "sim": {"dynamixel": {"models": ["XM540-W720", *MIXED[1:]]}}})
    text = str(caught.value)
    assert "\n" not in text and "sim.dynamixel.models" in text
    assert "unknown Dynamixel model 'XM540-W720'; did you mean XM540-W270? allowed: XM430-W350, " in text


@pytest.mark.parametrize("name", ["XM430-W210", "XH430-W350", "XH430-W210", "XM540-W270", "XM540-W150",
                                  "XL430-W250", "XC430-W150", "XL330-M288"])
def test_each_model_on_serial_emu_is_brought_up_by_the_arm_without_config(name):
    with open_backend_named("serial-emu", {"sim": {"dynamixel": {"models": [name] * 6}}}) as robot:
        robot.arm.configure()
        assert robot.arm.identity()["arm"] == f"dynamixel {name}"
        assert all(s.spec.name == name for s in robot.emulator.servos)
