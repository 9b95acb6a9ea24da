"""What a sweep fixes when it starts: each config as it read it (an edit while the sweep runs
reaches no run of it), the folder it holds (a second sweep there is refused, naming the
holder), and how many runs go at once (no more than the machine's cores)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from multiprocessing import connection
from pathlib import Path

import pytest

from hal.config_schema import ConfigError
from pointing.cli.main import _parser, main
from pointing.run.directory import RunDirectory
from pointing.setup.config import as_dict, config_hash, load
from pointing.sweep import command
from pointing.sweep import task as one
from pointing.sweep.plan import fix, swept_configs, tasks
from tests.pointing.run_helpers import quick_config, start, wait_for_stage
from tests.timing import BACKSTOP_S


def test_the_runs_get_the_config_as_read_when_the_sweep_started(tmp_path):
    config = quick_config(tmp_path, "[pointing]\neye_offset_m = 0.36\n")
    [swept] = swept_configs([config])
    as_read = as_dict(load(config, {"seed": 4}))
    config.write_text(config.read_text().replace("0.36", "0.38"))  # edited after the sweep read it
    out = tmp_path / "out"
    fix([swept], out)
    copy = out / swept.label / "config.toml"
    assert load(copy).pointing.eye_offset_m == 0.36
    assert config_hash(load(copy)) == swept.config_hash  # what was hashed is what the runs get
    assert as_dict(load(copy, {"seed": 4})) == as_read
    [planned] = tasks([swept], [0], out)
    assert planned.config == str(copy.resolve())

    # a run of it, as the sweep starts one: its own record of its config is the sweep's copy
    started = one.Started(planned)
    # readable when its worker printed more of it, as the sweep's engine waits on it
    while not started.read():
        assert connection.wait([started], timeout=BACKSTOP_S), "the run's worker said nothing"
    result = started.record()
    assert result["status"] == "made", result
    run = RunDirectory(Path(planned.run_dir))
    assert run.load_config().pointing.eye_offset_m == 0.36
    assert json.loads(run.file("metrics.json").read_text())["config_hash"] == config_hash(load(copy, {"seed": 0}))
    assert f"--config {copy.resolve()}" in Path(planned.log).read_text()


@pytest.mark.slow
def test_a_config_edited_while_the_sweep_runs_reaches_none_of_its_runs(tmp_path):
    config = quick_config(tmp_path, "[pointing]\neye_offset_m = 0.36\n")
    out = tmp_path / "out"
    proc = start("sweep", "--seeds", "0-1", "--config", str(config), "--jobs", "1", "--out", str(out))
    [swept] = swept_configs([config])
    original = tmp_path / "original.toml"
    original.write_text(config.read_text())
    first = out / swept.label / "seed-0"
    wait_for_stage(first, "b_reach_in_range", proc)  # the first run is under way, the second waits for its slot
    config.write_text(config.read_text().replace("0.36", "0.38"))
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    doc = json.loads((out / "sweep.json").read_text())
    assert [(r["config"], r["status"]) for r in doc["runs"]] == [(swept.label, "made")] * 2
    for seed in (0, 1):
        run = RunDirectory(out / swept.label / f"seed-{seed}")
        assert run.load_config().pointing.eye_offset_m == 0.36
        made = json.loads(run.file("metrics.json").read_text())["config_hash"]
        assert made == config_hash(load(original, {"seed": seed}))


def test_the_defaults_are_fixed_too(tmp_path):
    [swept] = swept_configs([Path("defaults")])
    fix([swept], tmp_path)
    copy = tmp_path / swept.label / "config.toml"
    assert as_dict(load(copy)) == as_dict(load(None)) and config_hash(load(copy)) == swept.config_hash


def test_a_second_sweep_on_a_held_out_is_refused_naming_the_holder(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    holder = RunDirectory(out)
    holder.acquire("--out")  # as a sweep holds it: another open of the folder, so the lock is not ours twice
    try:
        assert main(["sweep", "--seeds", "0-1", "--out", str(out)]) == 2
    finally:
        holder.release()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pointing: error: {out}: --out: is being written by pid {os.getpid()}")
    assert sorted(p.name for p in out.iterdir()) == []  # nothing written: no copies, no sweep.json


def test_the_lock_goes_with_the_sweep(tmp_path):
    """A sweep killed outright leaves no lock: the next one on the folder is not refused."""
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import sys; from pathlib import Path; "
                               "from pointing.run.directory import RunDirectory; "
                               "RunDirectory(Path(sys.argv[1])).acquire('--out'); print('held', flush=True); "
                               "import signal; signal.pause()", str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline() == "held\n"
        with pytest.raises(ConfigError, match=rf"is being written by pid {holder.pid} "):
            RunDirectory(out).acquire("--out")
    finally:
        holder.kill()
        holder.wait()
    again = RunDirectory(out)
    again.acquire("--out")  # the stale .writer it left is no lock
    again.release()


def _flags(jobs: int) -> argparse.Namespace:
    """`pointing sweep`'s flags as its parser makes them (every flag there, defaults filled)."""
    return _parser().parse_args(["sweep", "--seeds", "0-1", "--out", "out", "--jobs", str(jobs)])


def test_jobs_are_bounded_by_the_cores(monkeypatch):
    monkeypatch.setattr(os, "cpu_count", lambda: 4)
    for jobs in (1, 4):
        command._check_flags(_flags(jobs=jobs))
    for jobs in (0, 5, 999):
        with pytest.raises(ConfigError, match=rf"^--jobs: {jobs}: must lie in \[1, 4\]: at most one run per core"):
            command._check_flags(_flags(jobs=jobs))


def test_too_many_jobs_are_refused_before_anything_is_made(tmp_path, capsys):
    out = tmp_path / "out"
    too_many = (os.cpu_count() or 1) + 1
    assert main(["sweep", "--seeds", "0-99", "--jobs", str(too_many), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pointing: error: --jobs: {too_many}: must lie in [1, ")
    assert not out.exists()
