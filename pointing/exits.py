"""The one error boundary of every process the command line runs: how a command ends.

Every command ends in one of these ways: 0 done; 2 a user error (a bad file, flag, path,
permission or full disk: one line naming it, the field and what is allowed); 1 a device
fault (one line naming the device, after the arm was stopped) or the machine's memory
running out; 128 + the signal for Ctrl-C, SIGTERM and SIGHUP; or, for anything we did not
foresee, one line saying where the full traceback was written (`debug` prints it instead).
`pointing.cli.main` and a sweep's run process (`pointing.sweep.task`) both end through it.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
import traceback
from collections.abc import Callable

from hal.config_error import ConfigError, shorten
from hal.errors import HalError
from pointing import signals

__all__ = ["boundary", "say"]

# What the dynamic loader says when a lazily imported extension cannot be mapped: the
# memory limit, not a broken install.
_NO_MEMORY = ("failed to map segment", "Cannot allocate memory")


def boundary(command: Callable[[], int], *, debug: bool = False) -> int:
    """Run `command` (its return value is the exit code) with SIGTERM and SIGHUP raised as
    stops; whatever it raises becomes its one line on stderr and the exit code above.
    Raises nothing (SystemExit and a BaseException that is no stop pass through)."""
    try:
        with signals.raised():
            return command()
    except ConfigError as exc:
        return say(2, f"error: {exc}")
    except HalError as exc:
        return say(1, f"device error: {exc}")
    except KeyboardInterrupt as stop:
        return say(signals.exit_code(stop), f"stopped by {signals.named(stop)}")
    except BrokenPipeError:  # the reader went away (`| head`): nothing left to say to it
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except MemoryError:
        return say(1, _out_of_memory())
    except OSError as exc:
        # A path we were given cannot be used (permission, full disk, a file where a folder
        # belongs): the user's to fix, so name the path and the reason.
        where = exc.filename or "a file"
        return say(2, f"error: {where}: {exc.strerror or exc}")
    except ImportError as exc:
        if any(sign in str(exc) for sign in _NO_MEMORY):
            return say(1, _out_of_memory())
        return _internal(exc, debug)
    except Exception as exc:  # noqa: BLE001 - the boundary: one line, the rest in a file
        return _internal(exc, debug)


def _out_of_memory() -> str:
    return ("out of memory (the process's memory limit or the machine's); a run keeps its last checkpoint: "
            "free memory or raise the limit (ulimit -v), then resume it with pointing run --resume DIR")


def _internal(exc: BaseException, debug: bool) -> int:
    if debug:
        traceback.print_exc()
        return say(1, f"internal error: {type(exc).__name__}: {exc}")
    report = _write_traceback()
    return say(1, f"internal error: {type(exc).__name__}: {exc}; the full traceback is in {report} "
                  "(or run with --debug)")


def say(code: int, line: str) -> int:
    """`line` on stderr as the command's one line (`pointing: ...`, shortened); returns `code`."""
    print(f"pointing: {shorten(line)}", file=sys.stderr)
    return code


def _write_traceback() -> str:
    fd, path = tempfile.mkstemp(prefix=f"pointing-{time.strftime('%Y%m%d-%H%M%S')}-", suffix=".txt")
    with os.fdopen(fd, "w") as out:
        traceback.print_exc(file=out)
    return path
