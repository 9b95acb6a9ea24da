"""The interactive wizard driven through a pseudo-terminal, as a person would use it."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pexpect
import pytest

from calibration import calfile
from tests.terminal import terminal

ENV = {**os.environ, "NO_COLOR": "1", "TERM": "dumb", "COLUMNS": "200"}


def _as_from_a_shell() -> None:
    """Ctrl-C reaches the wizard as it does from a shell, whatever the test worker that spawns
    it ignores or blocks (a CI worker once passed on a SIGINT that never arrived)."""
    signal.pthread_sigmask(signal.SIG_SETMASK, [])
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wizard(*args: str, backend: str = "sim") -> pexpect.spawn:
    return terminal("calibrate", "--backend", backend, *args, env=ENV, encoding="utf-8", timeout=60,
                    dimensions=(50, 250), preexec_fn=_as_from_a_shell)


def _answer(child: pexpect.spawn, prompt: str, reply: str) -> None:
    child.expect_exact(prompt)
    child.sendline(reply)


def test_answers_typed_at_the_terminal_end_up_in_the_file(tmp_path: Path) -> None:
    out = tmp_path / "calibration.toml"
    child = _wizard("--out", str(out), "--steps", "hue,rest,cover")
    _answer(child, "Run it, or skip it", "")
    _answer(child, "Which region is the fingertip?", "1")
    _answer(child, "Which region is the object?", "")
    _answer(child, "Accept these ranges?", "n")
    _answer(child, "Adjust which range?", "object")
    _answer(child, "object: hue lower, upper", "320 341 0.3")  # three numbers: refused, asked again
    child.expect_exact("give four numbers")
    _answer(child, "object: hue lower, upper", "100 140 0.3 0.4")  # green: finds nothing
    child.expect_exact("finds no region")
    _answer(child, "Adjust which range?", "object")  # not offered for acceptance: asked again
    _answer(child, "object: hue lower, upper", "320 341 0.3 0.4")
    _answer(child, "Accept these ranges?", "")
    _answer(child, "Run it, or skip it", "run")
    _answer(child, "Rest pose, J1 J2 in deg", "100 200")  # outside the limits: refused, asked again
    child.expect_exact("outside the limits")
    _answer(child, "Rest pose, J1 J2 in deg", "100 75")
    _answer(child, "Rest area radius, px", "30")
    _answer(child, "Run it, or skip it", "skip")
    _answer(child, "Write", "")
    child.expect_exact("wrote")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 0
    cal = calfile.read(out)
    assert cal.object.hue_deg == (320.0, 341.0) and cal.object.value_min == 0.4
    assert cal.hand.hue_deg[0] < 30.0 < cal.hand.hue_deg[1]
    assert cal.rest.pose_deg == (100.0, 75.0) and cal.rest.radius_px == 30.0
    assert cal.cover is None and cal.limits is None  # skipped, and not run: left out


def test_ctrl_c_leaves_the_previous_file_untouched(tmp_path: Path) -> None:
    out = tmp_path / "calibration.toml"
    first = _wizard("--out", str(out), "--steps", "eye")
    _answer(first, "Eye point", "0.3")
    _answer(first, "Write", "")
    first.expect(pexpect.EOF)
    first.close()
    assert first.exitstatus == 0
    before = out.read_bytes()
    child = _wizard("--out", str(out), "--steps", "eye,cover")
    child.expect_exact("Run it, or skip it")
    child.sendintr()
    try:
        child.expect_exact("untouched", timeout=20)
    except pexpect.TIMEOUT:  # seen once on a loaded CI machine: the first ^C lost; a person presses again
        child.sendintr()
        child.expect_exact("untouched")
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 130
    assert out.read_bytes() == before and list(tmp_path.glob("calibration.*.toml")) == []


def test_re_running_one_step_keeps_the_others(tmp_path: Path) -> None:
    out = tmp_path / "calibration.toml"
    for reply in ("0.3", "0.36"):
        child = _wizard("--out", str(out), "--steps", "eye")
        _answer(child, "Eye point", reply)
        _answer(child, "Write", "")
        child.expect(pexpect.EOF)
        child.close()
    cover = _wizard("--out", str(out), "--steps", "cover")
    _answer(cover, "Cover threshold", "8")
    _answer(cover, "Write", "")
    cover.expect(pexpect.EOF)
    cover.close()
    cal = calfile.read(out)
    assert cal.eye.offset_m == 0.36 and cal.cover.threshold_px == 8.0
    assert len(list(tmp_path.glob("calibration.*.toml"))) == 2  # every earlier file kept


@pytest.mark.parametrize("steps, words", [("hue,teleport", "unknown step teleport"), (",", "unknown step")])
def test_unknown_step_is_refused(tmp_path: Path, steps: str, words: str) -> None:
    child = _wizard("--out", str(tmp_path / "c.toml"), "--steps", steps)
    child.expect_exact(words)
    child.expect(pexpect.EOF)
    child.close()
    assert child.exitstatus == 2 and not (tmp_path / "c.toml").exists()
