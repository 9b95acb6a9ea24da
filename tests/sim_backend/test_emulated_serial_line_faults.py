"""On serial-emu with random line faults and no retries, repeated `run --resume` always
finish, and where the fault-free run ends.

With `retries = 0` a reply lost twice in one control step (the sync read and the single read
after it) is a DeviceFault: the run exits 1 with a checkpoint of the tick as it began, and
`run --resume` repeats that tick. The first session's faults come from `fault_seed`, a
resumed session's (and the evaluation's) are drawn afresh, so no resume is stopped by the
very reply that stopped the one before. Losing replies changes what is retried, never where
the arm goes, so the resumed run's metrics are the fault-free run's, the line aside.
"""

from __future__ import annotations

import json

import pytest

from tests.pointing.run_helpers import comparable, metrics, pointing, quick_config, run_to_the_end

pytestmark = pytest.mark.slow

LINE = "[sim.dynamixel]\ntimeout_s = 0.01\nfast_sync_read = false\n"  # the path a lost reply of one servo takes
MAX_SESSIONS = 40  # two to five are needed here; a run stuck on one fault would need them all


def _same(m: dict) -> dict:
    return {k: v for k, v in comparable(m).items() if k not in ("config_hash", "line_faults")}


@pytest.fixture(scope="module")
def fault_free(tmp_path_factory):
    directory = tmp_path_factory.mktemp("fault-free")
    # 10 ms is short on a loaded machine: late replies can fault the reference run too
    done = run_to_the_end("--backend", "serial-emu", "--config", str(quick_config(directory, LINE)),
                          out=directory / "run")
    assert done.returncode == 0, done.stderr
    return metrics(directory / "run")


def test_repeated_resumes_of_a_run_on_a_lossy_line_always_finish(tmp_path, fault_free):
    # fault_seed 1 stops the first session in stage (a); the sessions after it draw their own
    config = quick_config(tmp_path, LINE + "drop_p = 0.0015\nretries = 0\nfault_seed = 1\n")
    run = tmp_path / "run"
    start = ("run", "--backend", "serial-emu", "--config", str(config), "--out", str(run))
    done = pointing(*start)
    sessions = 1
    while done.returncode != 0 and sessions < MAX_SESSIONS:
        assert done.returncode == 1, done.stderr
        last = done.stderr.strip().splitlines()[-1]
        assert last.startswith("pointing: device error: serial-emu-arm ") and "after 0 retries" in last, last
        # A fault before the first checkpoint (a late reply at bring-up, on a busy machine)
        # leaves nothing to resume: the run begins again in the same directory.
        done = pointing("run", "--resume", str(run)) if (run / "checkpoint.npz").exists() else pointing(*start)
        sessions += 1
    assert done.returncode == 0, f"not finished after {sessions} sessions: {done.stderr[-500:]}"
    assert sessions > 1, "no fault struck: the line was not lossy enough to test anything"

    m = metrics(run)
    assert m["finished"] is True and m["pointing"]["episodes"] == 2
    assert _same(m) == _same(fault_free)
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
    # (the fault-free run may see a reply late under load, in wall time: retried, never a fault)
    assert fault_free["line_faults"]["dynamixel"]["device_faults"] == 0
