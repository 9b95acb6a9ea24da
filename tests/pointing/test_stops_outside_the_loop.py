"""SIGTERM, SIGHUP and the end of input outside the run's loop end a command as Ctrl-C does:
one line, 128 + the signal's number, nothing lost that Ctrl-C keeps."""

from __future__ import annotations

import os
import signal
import sys

import pexpect
import pytest

from tests.pointing.run_helpers import command, metrics, pointing, quick_config, quick_run
from tests.terminal import terminal

BACKSTOP_S = 600  # a prompt that never comes fails the test instead of hanging it


def _spawn(*args: str) -> pexpect.spawn:
    return terminal(*args, timeout=BACKSTOP_S, dimensions=(50, 200))


def _ended(child: pexpect.spawn) -> str:
    child.expect(pexpect.EOF)
    child.close()
    return child.before.decode(errors="replace")


def test_the_wizard_at_the_end_of_its_input_is_one_line_and_exit_2(tmp_path):
    out = tmp_path / "calibration.toml"
    done = pointing("calibrate", "--out", str(out))  # stdin: the test's, empty
    assert done.returncode == 2, done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("pointing: error: standard input: closed before the wizard finished")
    assert "internal error" not in done.stderr and not out.exists()


@pytest.mark.parametrize("kind", ["directory", "fifo"])
def test_the_wizard_refuses_an_out_that_is_no_file_before_asking_anything(tmp_path, kind):
    out = tmp_path / "calibration.toml"
    out.mkdir() if kind == "directory" else os.mkfifo(out)
    done = command("calibrate", "--auto", "--backend", "sim", "--out", str(out))
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        f"pointing: error: --out: {out}: is {'a directory' if kind == 'directory' else 'not a regular file'}; "
        f"give the path of a calibration file (e.g. {out}/calibration.toml)"]
    assert [p.name for p in tmp_path.iterdir()] == ["calibration.toml"]  # nothing renamed, nothing written
    assert out.is_dir() if kind == "directory" else out.is_fifo()


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_in_the_wizard_is_a_stop_like_ctrl_c(tmp_path, stop):
    child = _spawn("calibrate", "--out", str(tmp_path / "calibration.toml"))
    child.expect(r"\[run/skip\]")
    child.kill(stop)
    said = _ended(child)
    assert child.exitstatus == 128 + stop, said
    assert f"stopped by {signal.Signals(stop).name}" in said


@pytest.mark.slow
def test_sigterm_in_the_evaluation_keeps_the_session_and_says_so(tmp_path):
    config = tmp_path / "pointing.toml"
    config.write_text("[record]\nenabled = false\nfigures = false\n")
    child = _spawn("run", "--config", str(config), "--demonstrator", "person", "--episodes", "1",
                   "--out", str(tmp_path / "run"))
    while child.expect([r"evaluation, reach target 1 of 10\] Put", r"pointing at the object\? Type p",
                        r"then press Enter"]) != 0:
        child.sendline("p" if "Type p" in child.after.decode() else "")
    child.kill(signal.SIGTERM)
    said = _ended(child)
    assert child.exitstatus == 143, said
    assert "pointing: stopped by SIGTERM" in said
    m = metrics(tmp_path / "run")
    assert m["finished"] and m["evaluation"]["status"] == "stopped"


class _DroppedByAFinaliser:
    """Garbage whose finaliser the signal lands in: Python prints the handler's exception there
    and drops it (what made the test above wait at its prompt, once in fifteen suites)."""

    def __init__(self, signum: int) -> None:
        self.signum = signum

    def __del__(self) -> None:
        signal.raise_signal(self.signum)
        for _ in range(3):  # the handler runs at a bytecode boundary: here, inside the finaliser
            pass


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_stop_a_finaliser_dropped_is_raised_at_the_next_prompt(monkeypatch, signum):
    import io

    from hal.lab.keyboard_demonstrator import KeyboardDemonstrator
    from pointing import signals

    monkeypatch.setattr(signal, "getsignal", lambda s: signal.default_int_handler if s == signal.SIGINT else None)
    dropped: list[BaseException] = []
    monkeypatch.setattr(sys, "unraisablehook", lambda raised: dropped.append(raised.exc_value))
    read, write = os.pipe()
    os.write(write, b"\n")  # an answer waits: without the stop kept, the prompt returns it
    person = KeyboardDemonstrator(stdin=os.fdopen(read), stdout=io.StringIO())
    try:
        with signals.raised():
            _DroppedByAFinaliser(signum)  # collected at once
            assert [type(e) for e in dropped] == [signals.Terminated if signum != signal.SIGINT else KeyboardInterrupt]
            with pytest.raises(KeyboardInterrupt) as stop:
                person._ask("Put the object down, then press Enter.", "a placement")
        assert signals.exit_code(stop.value) == 128 + signum
        person._in.close()
        with signals.raised():  # the stop was withdrawn when the command it belonged to ended
            person._in = io.StringIO("\n")
            assert person._ask("again", "a placement") == ""
    finally:
        os.close(write)


@pytest.mark.slow
def test_sighup_at_a_prompt_of_the_loop_checkpoints_and_says_how_to_resume(tmp_path):
    config = tmp_path / "pointing.toml"
    config.write_text("[record]\nenabled = false\nfigures = false\n")
    child = _spawn("run", "--config", str(config), "--demonstrator", "person", "--episodes", "1",
                   "--out", str(tmp_path / "run"))
    child.expect(r"placement 1\] Put the object")
    child.kill(signal.SIGHUP)
    said = _ended(child)
    assert child.exitstatus == 129, said
    assert "stopped by SIGHUP" in said and f"pointing run --resume {tmp_path / 'run'}" in said
    assert (tmp_path / "run" / "checkpoint.npz").exists()


@pytest.mark.slow
def test_a_resume_of_a_finished_run_draws_the_figures_a_stop_left_undrawn(tmp_path):
    config = tmp_path / "pointing.toml"
    config.write_text(quick_run(1, figures=True, record="enabled = false\n"))
    run = tmp_path / "run"
    assert command("run", "--config", str(config), "--out", str(run)).returncode == 0
    (run / "figures" / "fig9_excitation.png").unlink()  # as a stop in the middle of drawing leaves them
    (run / "figures" / "pointing_success.png").unlink()
    again = command("run", "--resume", str(run))
    assert again.returncode == 0, again.stderr
    assert "drew the figures a stop had left undrawn (fig9_excitation.png, pointing_success.png)" in again.stderr
    assert (run / "figures" / "fig9_excitation.png").is_file() and (run / "figures" / "pointing_success.png").is_file()


@pytest.mark.slow
def test_a_busy_live_port_is_refused_naming_the_flag_and_leaves_a_directory_a_new_run_may_use(tmp_path):
    import socket

    config = tmp_path / "pointing.toml"
    config.write_text(quick_run(1, evaluation=""))
    run = tmp_path / "run"
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        busy = command("run", "--config", str(config), "--live", "--live-port", str(port), "--out", str(run))
    assert busy.returncode == 2, busy.stderr
    assert busy.stderr.strip().splitlines()[-1].startswith(f"pointing: error: --live-port: {port}: cannot be served")
    resumed = command("run", "--resume", str(run))
    assert resumed.returncode == 2 and "never reached its first one" in resumed.stderr
    assert "start it again: `pointing run --out` this directory" in resumed.stderr
    again = command("run", "--config", str(config), "--out", str(run))
    assert again.returncode == 0, again.stderr
    assert (run / "metrics.json").is_file() and not (run / "session-2.mcap").exists()


@pytest.mark.slow
def test_a_run_whose_directory_is_deleted_under_it_stops_naming_it_and_makes_no_new_one(tmp_path):
    import shutil

    config = tmp_path / "pointing.toml"
    config.write_text("[learner]\nepisodes = 3\ncheckpoint_every = 20\n[record]\nenabled = false\nfigures = false\n")
    run = tmp_path / "run"
    child = _spawn("run", "--config", str(config), "--demonstrator", "person", "--out", str(run))
    child.expect(r"placement 1\] Put the object")  # the run holds its directory, and waits
    # As `rm -rf` does it while the run still writes there (the stage's checkpoint goes on
    # behind the prompt, the person's view is renewed): a file renamed away mid-scan is no
    # error, and a file made after it leaves the directory to remove again.
    while run.exists():
        shutil.rmtree(run, ignore_errors=True)
    child.sendline("")
    while child.expect([r"then press Enter\.", pexpect.EOF]) == 0:
        child.sendline("")
    child.close()
    said = child.before.decode(errors="replace")
    assert child.exitstatus == 2, said
    assert f"pointing: error: {run}: was deleted while the run was writing it" in said
    assert not run.exists()


def test_a_checkpoint_whose_directory_is_deleted_as_it_is_written_says_the_directory_was_deleted(tmp_path,
                                                                                                monkeypatch):
    """The other order: the directory goes before the checkpoint written behind the loop opens
    its file. That write's failure is reported at the next checkpoint as the deletion it was."""
    import shutil

    from pointing.run.write_behind import WriteBehind

    run = tmp_path / "run"
    submit = WriteBehind.submit

    def deleted_first(self, write):
        def write_into_a_deleted_directory():
            shutil.rmtree(run)
            write()
        submit(self, write_into_a_deleted_directory)

    monkeypatch.setattr(WriteBehind, "submit", deleted_first)
    done = command("run", "--config", str(quick_config(tmp_path)), "--out", str(run))
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith(
        f"pointing: error: {run}: was deleted while the run was writing it"), done.stderr
    assert not run.exists()
