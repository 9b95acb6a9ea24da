"""The serial line as a lab's may be: clean, losing one reply in a thousand, and losing replies with
no retries, where only `run --resume` carries the run on. Each run ends where the clean line's
run ends: losing replies changes what is retried, never where the arm goes.

The clean run is the suite's quick run on serial-emu (the servos with Fast Sync Read), and its
replay from the recording alone is identical. The lossy lines are emulated without Fast Sync
Read (`fast_sync_read = false`, as older firmware), so the arm polls by sync read: the path where
one servo's lost reply is seen at once and completed from the retry (the fast read's lost
replies are retried in test_emulated_serial.py). Their reply timeout is `[sim.dynamixel]
timeout_s = 0.05`: the emulator's pty answers a sync read of six servos in about half a
millisecond on a quiet machine, and a loaded one can hold a reply back for tens of
milliseconds; a late reply that is not a lost one would shift the seeded draws of which
replies are lost, and with no retries fault the run where the seed says nothing is lost.

With `retries = 0` a reply lost twice in one control step (the sync read and the single read
after it) is a DeviceFault: the run exits 1 with a checkpoint of the tick as it began, and
`run --resume` repeats that tick. The first session's faults come from `fault_seed`, a
resumed session's (and the evaluation's) are drawn afresh, so no resume is stopped by the
very reply that stopped the one before.
"""

from __future__ import annotations

import json

import pytest

import pointing.run.runner
from pointing.record.reading import read_session
from tests.pointing.run_helpers import (
    STAGES,
    assert_short_run_finishes,
    command,
    comparable,
    metrics,
    quick_config,
)

# one worker for the module: the clean line's run is a module fixture, made once
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("serial_line")]

LINE = "[sim.dynamixel]\ntimeout_s = 0.05\nfast_sync_read = false\n"  # the path a lost reply of one servo takes
MAX_SESSIONS = 40  # a few are needed, more on a loaded machine; a run stuck on one fault would need them all


def _same(m: dict) -> dict:
    return {k: v for k, v in comparable(m).items() if k not in ("config_hash", "line_faults")}


@pytest.fixture(scope="module")
def clean_line(tmp_path_factory):
    """The whole experiment through the real protocol code on a line that loses nothing."""
    directory = tmp_path_factory.mktemp("clean-line")
    assert_short_run_finishes("serial-emu", directory)
    return directory / "run"


def test_a_short_run_on_the_serial_line_replays_identical(clean_line):
    (segment,) = read_session(clean_line)
    assert segment.session["backend"] == "serial-emu" and not segment.truncated
    assert segment.counts["/arm/joints"] > 100 and segment.counts["/camera/image"] >= 5
    done = command("replay", str(clean_line), "--json")
    assert done.returncode == 0, done.stderr + done.stdout
    result = json.loads(done.stdout)  # one JSON document, nothing else
    assert result["identical"] is True, result


def test_a_full_run_with_dropped_replies_finishes_where_the_clean_line_does(
        tmp_path, monkeypatch, clean_line):
    robots = []
    open_robot = pointing.run.runner.open_robot

    def kept(*args, **kwargs):
        robots.append(open_robot(*args, **kwargs))
        return robots[-1]

    monkeypatch.setattr(pointing.run.runner, "open_robot", kept)
    config = quick_config(tmp_path, LINE + "drop_p = 0.001\nfault_seed = 3\n")
    out = tmp_path / "run"
    start = ("run", "--backend", "serial-emu", "--config", str(config), "--out", str(out))
    done = command(*start)
    # A reply late three times over (a loaded machine) is a device fault, which
    # stops the run resumably, as on the lab's line; how many stops a load makes is the load's,
    # so the sessions are bounded only against a run stuck on one fault.
    resumes = sessions = 0
    while done.returncode == 1 and sessions < MAX_SESSIONS:
        sessions += 1
        if (out / "config.toml").is_file():
            resumes += 1
            done = command("run", "--resume", str(out))
        else:  # the fault came at configure, before the run began (nothing kept): begin it again
            done = command(*start)
    assert done.returncode == 0, f"not finished after {sessions} sessions: {done.stderr[-2000:]}"

    m = metrics(out)
    assert m["backend"] == "serial-emu" and m["finished"] is True
    assert {s["name"] for s in m["stages"]} == STAGES
    assert _same(m) == _same(metrics(clean_line))
    line = m["line_faults"]["dynamixel"]  # the run's own line, as metrics.json reports it
    assert line["timeouts"] > 0 and line["skipped_replies"] > 0 and line["retries"] > 0
    assert line["requests"] > line["timeouts"]
    assert robots, "the run opened no backend"
    # Every session's and the evaluation's own robot: lost replies were counted and retried
    # (most seen at once, when a later servo of the sync read answered); only the faults the
    # resumes met became faults.
    assert sum(robot.emulator.faults.injected["dropped"] for robot in robots) > 0
    for counter in ("timeouts", "skipped_replies", "retries"):
        assert sum(getattr(robot.lab_arm.stats, counter) for robot in robots) > 0
    assert sum(robot.lab_arm.counters.device_faults for robot in robots) >= resumes


def test_repeated_resumes_of_a_run_on_a_lossy_line_always_finish(tmp_path, clean_line):
    # fault_seed 1 stops the first session in stage (a); the sessions after it draw their own
    config = quick_config(tmp_path, LINE + "drop_p = 0.003\nretries = 0\nfault_seed = 1\n")
    run = tmp_path / "run"
    start = ("run", "--backend", "serial-emu", "--config", str(config), "--out", str(run))
    done = command(*start)
    sessions = 1
    while done.returncode != 0 and sessions < MAX_SESSIONS:
        assert done.returncode == 1, done.stderr
        last = done.stderr.strip().splitlines()[-1]
        assert last.startswith("pointing: device error: serial-emu-arm ") and "after 0 retries" in last, last
        # A fault before the first checkpoint (a late reply at bring-up, on a busy machine)
        # leaves nothing to resume: the run begins again in the same directory.
        done = command("run", "--resume", str(run)) if (run / "checkpoint.npz").exists() else command(*start)
        sessions += 1
    assert done.returncode == 0, f"not finished after {sessions} sessions: {done.stderr[-500:]}"
    assert sessions > 1, "no fault struck: the line was not lossy enough to test anything"

    m = metrics(run)
    assert m["finished"] is True and m["pointing"]["episodes"] == 2
    assert _same(m) == _same(metrics(clean_line))
    log = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    faults = [i for i, e in enumerate(log) if e["kind"] == "fault"]
    # Each fault the log keeps is followed by the resume that repeated its tick.
    assert all(log[i + 1]["kind"] == "resumed" and log[i + 1]["tick"] == log[i]["tick"] for i in faults)

    line = m["line_faults"]["dynamixel"]  # summed over the sessions
    assert line["timeouts"] > 0 and line["sync_read_fallbacks"] > 0 and line["retries"] == 0
    # Faults in a tick are in the log; one in the evaluation (after the last tick) is not, but
    # it was a session that ended in a fault and resumed all the same.
    assert line["device_faults"] >= len(faults)
    assert "line faults (dynamixel)" in done.stdout and "timeouts" in done.stdout
