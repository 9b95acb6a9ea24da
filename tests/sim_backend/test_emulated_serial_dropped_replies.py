"""Under 2 % dropped status replies a whole `pointing run --backend serial-emu` still finishes
(resumed, should a busy machine turn late replies into a fault).

The run is the suite's quick run (every LCAS stage, stage (a) cut at 100 stimuli, a small
evaluation), driven through the CLI in this process so the arm's counters can be read after
it. The reply timeout is `[sim.dynamixel] timeout_s = 0.01`: the emulator's pty answers a
sync read of six servos in about half a millisecond, so 10 ms only costs time when a reply
really is lost. The servos are emulated without Fast Sync Read (`fast_sync_read = false`, as
older firmware), so the arm polls by sync read: that is the path where one servo's lost reply is
seen at once and completed from the retry; the fast read's lost replies are retried in
test_emulated_serial.py.
"""

from __future__ import annotations

import json

import pytest

import pointing.run.runner
from pointing.cli.main import main
from tests.pointing.run_helpers import QUICK_RUN, STAGES

pytestmark = pytest.mark.slow

CONFIG = QUICK_RUN + """\
[sim.dynamixel]
fast_sync_read = false
drop_p = 0.02
fault_seed = 3
timeout_s = 0.01
"""


def test_a_full_run_with_two_percent_dropped_replies_finishes(tmp_path, monkeypatch):
    robots = []
    open_robot = pointing.run.runner.open_robot

    def kept(*args, **kwargs):
        robots.append(open_robot(*args, **kwargs))
        return robots[-1]

    monkeypatch.setattr(pointing.run.runner, "open_robot", kept)
    config = tmp_path / "dropped.toml"
    config.write_text(CONFIG)
    out = tmp_path / "run"
    code = main(["run", "--backend", "serial-emu", "--config", str(config), "--out", str(out)])
    # 10 ms is short on a loaded machine: three late replies in a row are a device fault, which
    # stops the run resumably, as on the lab's line. A few resumes must then finish it.
    resumes = attempts = 0
    while code == 1 and attempts < 5:
        attempts += 1
        if (out / "config.toml").is_file():
            resumes += 1
            code = main(["run", "--resume", str(out)])
        else:  # the fault came at configure, before the run began (nothing kept): begin it again
            code = main(["run", "--backend", "serial-emu", "--config", str(config), "--out", str(out)])
    assert code == 0

    m = json.loads((out / "metrics.json").read_text())
    assert m["backend"] == "serial-emu" and m["finished"] is True
    assert {s["name"] for s in m["stages"]} == STAGES
    assert m["pointing"]["episodes"] == 2 and m["evaluation"]["n_reach"] == 3
    line = m["line_faults"]["dynamixel"]  # the run's own line, as metrics.json reports it
    assert line["timeouts"] > 0 and line["skipped_replies"] > 0 and line["retries"] > 0
    # Every fault that stopped a session is counted; on a busy machine a late reply can also
    # fault a bring-up that is then begun again, so the count may exceed the resumes.
    assert line["device_faults"] >= resumes and line["requests"] > line["timeouts"]
    assert robots, "the run opened no backend"
    # Every session's and the evaluation's own robot: lost replies were counted and retried
    # (most seen at once, when a later servo of the sync read answered); only the faults the
    # resumes met became faults.
    assert sum(robot.emulator.faults.injected["dropped"] for robot in robots) > 0
    for counter in ("timeouts", "skipped_replies", "retries"):
        assert sum(getattr(robot.lab_arm.stats, counter) for robot in robots) > 0
    assert sum(robot.lab_arm.counters.device_faults for robot in robots) >= resumes
