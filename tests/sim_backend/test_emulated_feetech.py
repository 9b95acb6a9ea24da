"""The `feetech-emu` backend: FeetechArm over a pty to emulated STS3215 servos that are the sim
arm; homing through the servos' own (sign-magnitude, subtracted) homing offset; and a quick
run of the whole experiment through every stage."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from pointing.cli.main import main
from tests.pointing.run_helpers import STAGES, metrics, move_and_compare_with_the_sim, open_backend_named

TICK = 2 * math.pi / 4096


def test_the_arm_moves_the_sim_over_the_feetech_protocol_inside_its_firmware_limits():
    with open_backend_named("feetech-emu") as robot:
        emulator = move_and_compare_with_the_sim(robot, [50.0, 140.0], atol_deg=0.1)
        arm = robot.lab_arm
        assert arm.negotiated() == {"read": "sync read (the protocol has no fast sync read)"}
        assert arm.identity()["arm"] == "feetech STS3215"
        limits = {i: (emulator.servo(i).get("min_angle_limit"), emulator.servo(i).get("max_angle_limit"))
                  for i in arm.ids}
        assert limits == arm.limit_ticks and all(emulator.servo(i).get("lock") == 1 for i in arm.ids)
        assert all(r.applied == r.received for r in emulator.goal_log)  # nothing beyond the limits was sent
        assert set(arm.line_counters()) == {"feetech"} and arm.stats.failures == 0


def test_homing_on_feetech_emu_cancels_random_encoder_offsets():
    rng = random.Random(12)
    offsets = [rng.choice([-1, 1]) * rng.randint(30, 500) for _ in range(2)] + [0, 0, 0, 0]
    with open_backend_named("feetech-emu", {"sim": {"feetech": {"encoder_offset_ticks": offsets}}}) as robot:
        world, arm, emulator = robot.world, robot.arm, robot.emulator
        arm.configure()
        truth, _ = world.arm.read()  # the person holds the arm where the physics has it
        assert np.all(np.abs(arm.read().positions - truth) > math.radians(2.0))
        homing = arm.homing()
        assert homing is not None
        records = homing.home(dict(zip(arm.joint_names, truth)))
        # The firmware subtracts its offset: the offset that cancels an encoder mounted +n off is +n.
        assert [r.offset for r in records] == offsets[:2]
        assert [r.where for r in records] == ["homing offset (address 31)"] * 2
        servo = emulator.servo(1)
        assert servo.saved_eeprom[31:33] == servo.memory[31:33]  # written to stay through a power cycle
        assert np.all(np.abs(arm.read().positions - truth) <= TICK)
        arm.activate()
        goal = np.radians([60.0, 150.0])
        result = arm.move_to(goal)
        moved, _ = world.arm.read()
        assert np.all(np.abs(moved - goal) <= arm.safety.arrival_tolerance)
        assert np.allclose(result.state.positions, moved, atol=math.radians(0.1))


# The quickest run that crosses every stage here: two episodes (the second reaches stage d),
# stage (a) and (b) cut at 40 stimuli, two targets of each kind; in this process, so no
# interpreter and PyBullet start on top (5 s on this machine, against 8 s for the suite's
# quick run by subprocess).
# Every stage, stage (d) included: with the readings before departures 6 to 11
# (docs/old-reading.toml) the second episode's attempts need random moves on this seed; with
# today's defaults they may not, and the protocol would then not be crossed in stage (d).
QUICKEST = """\
[learner]
episodes = 2
max_stimuli_per_stage = 40
reach_refine_passes = 0
reach_replay_growth = "first_pass"
keep_pattern = "captured"
at_limit_applies = "all"
replay_passes = 2
straight_elbow = "stored"
[learner.mran]
e3_clock = "every"
[vision]
partly_hidden = "visible"
[learner.attempt]
q_initial = 0.0
executable_only = false
[sim]
reaction_tolerance_deg = 3.0
[evaluation]
reach_targets = 2
point_targets = 2
[record]
figures = false
"""


@pytest.mark.slow
def test_a_quick_run_crosses_every_stage_on_feetech_emu(tmp_path):
    config = tmp_path / "quickest.toml"
    config.write_text(QUICKEST)
    out = tmp_path / "run"
    assert main(["run", "--backend", "feetech-emu", "--config", str(config), "--out", str(out)]) == 0
    m = metrics(out)
    assert m["backend"] == "feetech-emu" and m["finished"] is True
    assert m["pointing"]["episodes"] == 2 and {s["name"] for s in m["stages"]} == STAGES
    assert m["evaluation"]["n_reach"] == 2 and m["evaluation"]["n_point"] == 2
    line = m["line_faults"]["feetech"]
    assert line["requests"] > 1000 and line["failures"] == 0
