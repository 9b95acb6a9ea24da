"""A full disk or a file-size limit (RLIMIT_FSIZE: the same EFBIG / ENOSPC a write gets) ends a
run with one line naming the file, exit 2, and a directory that resumes to the uninterrupted
run's end once there is room."""

from __future__ import annotations

import resource
import subprocess
import sys

import pytest

from tests.pointing.run_helpers import command, comparable, metrics, quick_run

pytestmark = pytest.mark.slow


# Only the limited session needs a process of its own (the limit is the process's); the resume
# and the reference run, without a limit, run in the test's process.


def _run(*args: str, limit_bytes: int | None = None) -> subprocess.CompletedProcess:
    def limited() -> None:
        if limit_bytes is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, resource.RLIM_INFINITY))

    return subprocess.run([sys.executable, "-m", "pointing.cli", "run", *args], capture_output=True, text=True,
                          preexec_fn=limited, timeout=600)


def test_a_recording_that_hits_the_limit_is_one_line_and_the_run_resumes_to_the_same_end(tmp_path):
    config = tmp_path / "pointing.toml"
    config.write_text(quick_run())  # its recording about 280 kB: the limit falls about half-way
    run = tmp_path / "run"
    full = _run("--config", str(config), "--out", str(run), limit_bytes=140_000)
    assert full.returncode == 2, full.stderr[-2000:]
    lines = full.stderr.strip().splitlines()
    assert lines[-1].startswith(f"pointing: error: {run / 'session.mcap'}: cannot be written (File too large)")
    assert len(lines) < 30 and "internal error" not in full.stderr  # no line per lost message
    assert command("run", "--resume", str(run)).returncode == 0
    whole = tmp_path / "whole"
    assert command("run", "--config", str(config), "--out", str(whole)).returncode == 0
    assert comparable(metrics(run)) == comparable(metrics(whole))


def test_a_checkpoint_that_hits_the_limit_names_its_file_and_the_run_resumes_from_the_one_before(tmp_path):
    config = tmp_path / "pointing.toml"
    config.write_text(quick_run(record="enabled = false\n"))
    run = tmp_path / "run"
    full = _run("--config", str(config), "--out", str(run), limit_bytes=30_000)
    assert full.returncode == 2, full.stderr[-2000:]
    last = full.stderr.strip().splitlines()[-1]
    assert last.startswith(f"pointing: error: {run / 'checkpoint.npz'}: File too large"), last
    assert not list(run.glob(".*.tmp"))  # nothing half-written left as if it were whole
    assert command("run", "--resume", str(run)).returncode == 0  # from the last checkpoint written whole
    assert metrics(run)["finished"] is True
