"""`pointing sweep` end to end: its runs are the runs made alone, on both engines; a failing
run is reported while the others finish; a sweep killed with SIGKILL finishes when started
again without redoing what it finished; `--report` redraws."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pointing.sweep.aggregate import describe
from tests.pointing.run_helpers import QUICK_RUN, comparable, metrics, pointing, quick_config, start, wait_for_stage

# one worker for the module: its runs are a module fixture, made once
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("test_sweep_runs")]

DRILL = "[sim]\nfail_arm_at_tick = 3\n"  # a run that ends at once with a device fault (exit 1)
JOBS = str(min(2, os.cpu_count() or 1))  # two at a time where the machine has the cores (--jobs is bounded by them)


def _sweep(*args: str) -> subprocess.CompletedProcess:
    return pointing("sweep", *args, timeout=900)


def _runs(out: Path) -> dict[tuple[str, int], dict]:
    doc = json.loads((out / "sweep.json").read_text())
    return {(r["config"].rsplit("-", 1)[0], r["seed"]): r for r in doc["runs"]}


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """Seeds 0-1 of a quick config and of a config whose runs fail, two at a time; and seed 1
    of the quick config made alone, as `pointing run` makes it."""
    root = tmp_path_factory.mktemp("sweep")
    # ten episodes: a run killed once its log shows stage (b) still has learning ahead of it
    # (six were about a second on this machine once the sim got faster; the kill must come first)
    config = quick_config(root, episodes=10, figures=True)  # a sweep's runs are ordinary runs, figures too
    drill = root / "drill.toml"
    drill.write_text(QUICK_RUN + DRILL)
    done = _sweep("--seeds", "0-1", "--config", str(config), "--config", str(drill), "--jobs", JOBS,
                  "--out", str(root / "out"))
    alone = pointing("run", "--config", str(config), "--seed", "1", "--out", str(root / "alone"))
    assert alone.returncode == 0, alone.stderr
    return root, config, done


def test_a_sweeps_runs_are_the_runs_made_alone(swept):
    root, _, done = swept
    runs = _runs(root / "out")
    assert runs[("quick", 1)]["status"] == "made"
    assert comparable(metrics(Path(runs[("quick", 1)]["directory"]))) == comparable(metrics(root / "alone"))
    seed0 = metrics(Path(runs[("quick", 0)]["directory"]))
    assert seed0["seed"] == 0 and seed0["finished"] and (Path(runs[("quick", 0)]["directory"]) / "figures").is_dir()


def test_failed_runs_are_reported_one_line_each_and_the_others_finish(swept):
    root, _, done = swept
    assert done.returncode == 1, done.stderr[-2000:]
    failures = [line for line in done.stderr.splitlines() if line.startswith("pointing: failed: ")]
    assert len(failures) == 2 and all("drill-" in line and "device error" in line for line in failures)
    assert "2 of 4 runs failed" in done.stderr
    runs = _runs(root / "out")
    assert [runs[("drill", s)]["status"] for s in (0, 1)] == ["failed", "failed"]
    assert runs[("drill", 0)]["exit_code"] == 1 and runs[("drill", 0)]["measures"] is None
    assert [runs[("quick", s)]["status"] for s in (0, 1)] == ["made", "made"]


def test_sweep_json_aggregates_the_runs_own_metrics(swept):
    root, _, _ = swept
    doc = json.loads((root / "out" / "sweep.json").read_text())
    short, drill = (c["label"] for c in doc["configs"])
    rates = [metrics(Path(r["directory"]))["evaluation"]["pointing_success_rate"]
             for r in doc["runs"] if r["config"] == short]
    assert len(rates) == 2
    assert doc["aggregate"][short]["measures"]["pointing_success_rate"] == describe(rates)
    assert (doc["aggregate"][short]["finished"], doc["aggregate"][drill]["failed"]) == (2, 2)
    share = doc["aggregate"][short]["targets"]["pointing_success_rate"]
    assert share["of"] == 2 and share["met"] == sum(rate >= 0.9 for rate in rates)


def test_report_prints_and_redraws_from_sweep_json(swept):
    root, _, done = swept
    out = root / "out"
    (out / "sweep.png").unlink()
    redrawn = _sweep("--report", str(out))
    assert redrawn.returncode == 0, redrawn.stderr
    assert redrawn.stdout == done.stdout  # the same table from the file as from the runs
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_dask_engine_makes_the_same_runs(swept, tmp_path):
    """One worker: seed 1 is made on the warm process that made seed 0 (`task.Worker`)."""
    root, config, _ = swept
    done = _sweep("--seeds", "0-1", "--config", str(config), "--engine", "dask", "--jobs", "1",
                  "--out", str(tmp_path / "dask"))
    assert done.returncode == 0, done.stderr[-3000:]
    local, dask = _runs(root / "out"), _runs(tmp_path / "dask")
    for seed in (0, 1):
        assert dask[("quick", seed)]["status"] == "made"
        assert comparable(metrics(Path(dask[("quick", seed)]["directory"]))) == \
            comparable(metrics(Path(local[("quick", seed)]["directory"])))


def test_a_sweep_killed_with_sigkill_finishes_without_redoing_finished_runs(swept, tmp_path):
    root, config, _ = swept
    out = tmp_path / "killed"
    args = ["--seeds", "0-1", "--config", str(config), "--jobs", "1", "--out", str(out)]
    proc = start("sweep", *args, stderr=subprocess.DEVNULL)
    label = json.loads((root / "out" / "sweep.json").read_text())["configs"][0]["label"]
    first, second = out / label / "seed-0", out / label / "seed-1"
    wait_for_stage(second, "b_reach_in_range", proc)  # into the run's loop, past its first checkpoints
    proc.kill()  # the sweep itself, as kill -9 PID: its run is told to stop (SIGTERM) and checkpoints
    proc.wait(timeout=30)
    assert (first / "metrics.json").exists() and not (second / "metrics.json").exists()
    finished_at = (first / "metrics.json").stat().st_mtime_ns

    again = _sweep(*args)
    assert again.returncode == 0, again.stderr[-3000:]
    runs = _runs(out)
    assert runs[("quick", 0)]["status"] == "skipped" and runs[("quick", 1)]["status"] == "resumed"
    assert (first / "metrics.json").stat().st_mtime_ns == finished_at
    kinds = [json.loads(line)["kind"] for line in (second / "events.jsonl").read_text().splitlines()]
    assert kinds.count("stopped") == 1 and kinds.count("resumed") == 1
    assert comparable(metrics(second)) == comparable(metrics(root / "alone"))


def test_a_run_killed_before_its_first_checkpoint_is_started_afresh(tmp_path):
    from pointing.sweep.plan import swept_configs

    drill = tmp_path / "drill.toml"
    drill.write_text(QUICK_RUN + DRILL)
    stale = tmp_path / "out" / swept_configs([drill])[0].label / "seed-0"
    stale.mkdir(parents=True)
    (stale / "config.toml").write_text("# written, then the process was killed\n")
    (stale / "events.jsonl").write_text("")
    done = _sweep("--seeds", "0", "--config", str(drill), "--out", str(tmp_path / "out"))
    # the drill's own fault, so the run was made, not refused as a directory that holds a run
    failures = [line for line in done.stderr.splitlines() if line.startswith("pointing: failed: ")]
    assert done.returncode == 1 and len(failures) == 1 and "device error" in failures[0], done.stderr
    assert "fail_arm_at_tick = 3" in (stale / "config.toml").read_text()
