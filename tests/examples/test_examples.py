"""The scripts in examples/ run as a user runs them (`python examples/X.py`), on small
workloads, and print what they promise."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.pointing.run_helpers import quick_run

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
# The quick run with one episode and a 4 + 4 evaluation, no figures.
TINY = quick_run(1, evaluation="reach_targets = 4\npoint_targets = 4\n")


def example(name: str, *args: str | Path) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *map(str, args)], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


@pytest.fixture
def tiny(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


def test_drive_arm_moves_in_degrees_is_clipped_at_a_limit_and_refuses_a_bare_number() -> None:
    out = example("drive_arm.py")
    assert "asked J1 90, J2 180 -> reached 90.0, 179.9" in out or "reached 90.0, 180.0" in out
    assert re.search(r"asked J1 120, J2 150 -> reached 109\.\d, 150\.0 +\(clipped: j1 120\.00 deg above limit", out)
    assert "refused: j1=1.2: a bare number has no unit" in out


def test_look_and_detect_sees_both_balls_within_a_pixel(tmp_path: Path) -> None:
    out = example("look_and_detect.py", "--out", tmp_path / "look.png")
    offs = [float(x) for x in re.findall(r"off by ([0-9.]+) px", out)]
    assert len(offs) == 2 and max(offs) < 1.0, out
    assert (tmp_path / "look.png").stat().st_size > 0


@pytest.mark.slow
def test_run_and_plot_then_read_its_session_with_the_stock_reader(tmp_path: Path, tiny: Path) -> None:
    run = tmp_path / "run"
    out = example("run_and_plot.py", "--episodes", "1", "--config", tiny, "--out", run)
    assert "a_babbling: iterations 0-" in out and "fresh targets: reach error" in out
    assert (run / "mran.png").stat().st_size > 0 and (run / "metrics.json").is_file()
    session = example("read_session.py", run / "session.mcap")
    for topic in ("/arm/joints", "/camera/image", "/learner", "/events"):
        assert re.search(rf"{topic}: [1-9]\d* messages", session), session
    assert "last learner tick: {'tick':" in session
    # the tour's next steps on that run: with --json, stdout is one JSON object and nothing else
    tour = (["evaluate", run, "--json", "--reach-targets", "2", "--point-targets", "2"], ["replay", run, "--json"])
    for args in tour:
        done = subprocess.run([sys.executable, "-m", "pointing.cli", *map(str, args)], capture_output=True, text=True,
                              timeout=300)
        assert done.returncode == 0, done.stderr
        assert isinstance(json.loads(done.stdout), dict), args
    assert json.loads(done.stdout)["identical"] is True


@pytest.mark.slow
def test_sweep_aggregate_reads_each_measures_mean_and_interval(tmp_path: Path, tiny: Path) -> None:
    tiny.write_text(TINY.replace("figures = false", "enabled = false\nfigures = false"))
    out = example("sweep_aggregate.py", "--seeds", "0-1", "--config", tiny, "--out", tmp_path / "sweep", "--jobs", "2")
    assert re.search(r"tiny-[0-9a-f]{8}: 2 runs finished, 0 failed", out), out
    assert re.search(r"pointing_success_rate: mean [0-9.]+ \[95 % CI [0-9.]+, [0-9.]+\], range", out), out
