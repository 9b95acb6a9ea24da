"""`pointing replay` is identical on every emulated backend (the wire between the learner and
the arm changes nothing in the tape) and across a kill -9 and a resume."""

from __future__ import annotations

import json
import os
import signal

import pytest

from pointing.record.reading import read_session
from tests.pointing.run_helpers import assert_short_run_finishes, metrics, pointing, quick_config, start, wait_for_stage

pytestmark = pytest.mark.slow


def _replayed(run_dir) -> dict:
    done = pointing("replay", str(run_dir), "--json")
    assert done.returncode == 0, done.stderr + done.stdout
    return json.loads(done.stdout)  # one JSON document, nothing else


# serial-emu's replay is in tests/sim_backend/test_emulated_serial_line_faults.py, where its
# run is also the clean line the lossy lines' runs must end at.
@pytest.mark.parametrize("backend", ["can-emu"])
def test_a_short_emulated_run_finishes_and_its_replay_is_identical(backend, tmp_path):
    """The whole experiment through the real protocol code (every stage), then the learner
    again from the recording alone."""
    assert_short_run_finishes(backend, tmp_path)
    (segment,) = read_session(tmp_path / "run")
    assert segment.session["backend"] == backend and not segment.truncated
    assert segment.counts["/arm/joints"] > 100 and segment.counts["/camera/image"] >= 5
    result = _replayed(tmp_path / "run")
    assert result["identical"] is True, result


def test_a_run_killed_mid_run_and_resumed_leaves_a_readable_recording_of_the_whole_session(tmp_path):
    # killed once the log shows stage (b) begun: stage (b) and six episodes still ahead of it
    config = quick_config(tmp_path, episodes=6)
    run_dir = tmp_path / "run"
    proc = start("run", "--config", str(config), "--out", str(run_dir), "--seed", "5")
    try:
        wait_for_stage(run_dir, "b_reach_in_range", proc)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    done = pointing("run", "--resume", str(run_dir))
    assert done.returncode == 0, done.stderr
    first, second = read_session(run_dir)
    assert first.path.name == "session.mcap" and second.path.name == "session-2.mcap"
    assert first.truncated and not second.truncated
    assert second.session["resumed"] is True
    # the killed segment reaches at least the checkpoint the second one resumed from: no tick is missing
    ticks_first = {m["tick"] for t, m in first.messages if t == "/learner"}
    ticks_second = {m["tick"] for t, m in second.messages if t == "/learner"}
    assert ticks_first and set(range(second.start_tick)) <= ticks_first
    assert min(ticks_second) == second.start_tick
    last = max(ticks_second)
    assert set(range(last + 1)) <= ticks_first | ticks_second
    assert metrics(run_dir)["finished"] is True
    result = _replayed(run_dir)
    assert result["identical"] is True and result["segments"] == 2, result
    assert result["truncated_segments"] == [str(first.path)]
