"""Ctrl-C and SIGTERM end a run cleanly and resumably; one run has one writer; --out is checked."""

from __future__ import annotations

import os
import signal

import pytest

from tests.pointing.run_helpers import (
    command,
    comparable,
    metrics,
    pointing,
    quick_config,
    quick_run,
    start,
    wait_for_stage,
)

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    directory = tmp_path_factory.mktemp("straight")
    # Ten episodes: the signal is sent once the log shows stage (c), which it shows only at a
    # checkpoint, and two episodes were over before a signal could reach them (eight were
    # about a quarter of a second of a quick run's CPU once its arm went twice as fast).
    config = quick_config(directory, episodes=10)
    done = command("run", "--config", str(config), "--out", str(directory / "run"))
    assert done.returncode == 0, done.stderr
    return config, metrics(directory / "run")


# SIGTERM takes the same path (pointing.signals); its own drills are in test_stops_outside_the_loop.
@pytest.mark.parametrize(("signum", "code", "stage", "times"), [(signal.SIGINT, 130, "c_attempt", 1),
                                                                  (signal.SIGINT, 130, "b_reach_in_range", 2)])
def test_a_signal_stops_at_a_tick_checkpoints_and_the_run_resumes_to_its_end(
        tmp_path, straight, signum, code, stage, times):
    config, expected = straight
    run = tmp_path / "run"
    proc = start("run", "--config", str(config), "--out", str(run))
    wait_for_stage(run, stage, proc)
    for _ in range(times):  # twice: Ctrl-C pressed again at once, while the first stop is written
        proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    lines = [line for line in err.splitlines() if line.startswith("pointing")]  # not the progress lines
    assert len(lines) == 1 and lines[0].startswith(f"pointing: stopped by {signal.Signals(signum).name} at tick ")
    assert f"pointing run --resume {run}" in lines[0]
    assert "Traceback" not in err and not (run / "metrics.json").exists()
    resumed = command("run", "--resume", str(run))
    assert resumed.returncode == 0, resumed.stderr
    # Ctrl-C resumes to the uninterrupted result: the checkpoint at the signal holds the run
    # as it stood at that tick boundary, the arm's motion included.
    assert comparable(metrics(run)) == comparable(expected)


def test_a_second_writer_of_a_run_is_refused_naming_the_holder(tmp_path, straight):
    config, _ = straight
    run = tmp_path / "run"
    # Far more episodes than the checks below can take, however loaded the machine: the run is
    # still writing when each of them asks.
    proc = start("run", "--config", str(config), "--episodes", "400", "--out", str(run))
    try:
        wait_for_stage(run, "b_reach_in_range", proc)
        before = (run / "config.toml").read_bytes()
        second = command("run", "--resume", str(run))
        assert second.returncode == 2
        assert second.stderr.strip() == (f"pointing: error: {run}: --resume: is being written by pid {proc.pid} "
                                         f"on {os.uname().nodename} since " + second.stderr.split(" since ")[1].strip())
        same_out = command("run", "--config", str(config), "--episodes", "400", "--out", str(run))
        assert same_out.returncode == 2 and f"pid {proc.pid}" in same_out.stderr
        assert (run / "config.toml").read_bytes() == before
    finally:
        proc.kill()
        proc.wait(timeout=30)
    # The lock went with the process: a resume takes it and writes its own checkpoints.
    resumed = start("run", "--resume", str(run))
    try:
        wait_for_stage(run, "b_reach_in_range", resumed)
    finally:
        resumed.kill()
        resumed.wait(timeout=30)


@pytest.mark.parametrize("kind", ["empty", "a file", "read-only"])
def test_an_unusable_out_is_refused_before_anything_starts(tmp_path, kind):
    if kind == "empty":
        out, word = "", "must name a directory"
    elif kind == "a file":
        (tmp_path / "f").write_text("x")
        out, word = str(tmp_path / "f"), "is a file"
    else:
        if os.geteuid() == 0:
            pytest.skip("root may write into a read-only directory")
        (tmp_path / "ro").mkdir(mode=0o500)
        out, word = str(tmp_path / "ro" / "run"), "cannot be written"
    before = sorted(p.name for p in tmp_path.iterdir())
    done = command("run", "--out", out)
    assert done.returncode == 2 and word in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before


# --- a signal at a tick the run does not checkpoint, sent from inside the loop ---------------

IN_PROCESS = quick_run(learner="checkpoint_every = 40\n")  # stage (b) is ticks 100-115, (c) 117-133


@pytest.fixture(scope="module")
def straight_in_process(tmp_path_factory):
    from pointing.run.directory import RunDirectory
    from pointing.run.runner import Runner
    from pointing.setup.config import load

    directory = tmp_path_factory.mktemp("straight-in-process")
    (directory / "c.toml").write_text(IN_PROCESS)
    config = load(directory / "c.toml")
    return config, Runner(config, RunDirectory(directory / "run")).start().metrics


@pytest.mark.parametrize(("tick", "stage"), [(105, "b_reach_in_range"), (125, "c_attempt")], ids=["stage-b", "stage-c"])
def test_a_signal_between_checkpoints_resumes_to_the_uninterrupted_result(tmp_path, straight_in_process, tick, stage):
    """Neither tick is a stage boundary nor a multiple of checkpoint_every in this run, so the
    checkpoint at the signal is one the uninterrupted run never takes."""
    from pointing.run.directory import RunDirectory
    from pointing.run.runner import Runner, Stopped

    config, expected = straight_in_process

    def interrupt(experiment):
        if experiment.state.tick == tick:
            assert experiment.state.stage == stage  # where the quick run's layout puts the tick
            signal.raise_signal(signal.SIGTERM)

    with pytest.raises(Stopped) as stopped:
        Runner(config, RunDirectory(tmp_path / "run"), on_tick=interrupt).start()
    assert stopped.value.tick == tick and stopped.value.exit_code == 143
    resumed = Runner(config, RunDirectory(tmp_path / "run")).resume()
    assert comparable(resumed.metrics) == comparable(expected)
