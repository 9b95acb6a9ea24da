"""The one error boundary: every way a command can end is its exit code and one line."""

from __future__ import annotations

import signal

import pytest

from hal.config_error import ConfigError
from hal.errors import HalError
from pointing import exits
from pointing.signals import Terminated


def _raising(exc: BaseException):
    def command() -> int:
        raise exc
    return command


@pytest.mark.parametrize(("exc", "code", "line"), [
    (ConfigError("f.toml", "learner.episodes", "must be > 0"), 2, "pointing: error: f.toml: learner.episodes"),
    (HalError("arm", "drive 2 stopped answering"), 1, "pointing: device error: "),
    (KeyboardInterrupt(), 130, "pointing: stopped by Ctrl-C"),
    (Terminated(signal.SIGTERM), 143, "pointing: stopped by SIGTERM"),
    (Terminated(signal.SIGHUP), 129, "pointing: stopped by SIGHUP"),
    (MemoryError(), 1, "pointing: out of memory"),
    # what the loader says when the memory limit stops a lazy import of an extension
    (ImportError("/x/_cv2.so: failed to map segment from shared object"), 1, "pointing: out of memory"),
    (OSError(28, "No space left on device", "/runs/a/metrics.json"), 2,
     "pointing: error: /runs/a/metrics.json: No space left on device"),
    (ImportError("No module named 'nothing'"), 1, "pointing: internal error: ImportError"),
    (ValueError("unforeseen"), 1, "pointing: internal error: ValueError: unforeseen; the full traceback is in"),
])
def test_each_ending_is_its_code_and_one_line(capsys, exc, code, line):
    assert exits.boundary(_raising(exc)) == code
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and err.startswith(line), err


def test_a_command_that_returns_gives_its_code(capsys):
    assert exits.boundary(lambda: 3) == 3
    assert capsys.readouterr() == ("", "")
