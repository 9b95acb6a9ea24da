"""SIGTERM and SIGHUP end a command the way Ctrl-C does, wherever it is.

Python raises KeyboardInterrupt for SIGINT and lets SIGTERM and SIGHUP kill the process at
once, so a `kill` or a closed terminal skipped everything Ctrl-C gets: the run's metrics
after an evaluation it stopped, the wizard's kept answers, the sweep's sweep.json, the one
line. Raised as a KeyboardInterrupt of their own, they take the same paths; the exit code
tells them apart (128 + the signal's number, as shells report it). The run's loop still
notes them and stops at the next tick boundary (`pointing.run.runner`).
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

RAISED = (signal.SIGTERM, signal.SIGHUP)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived (`signum`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = signum


def _raise(signum: int, _frame: object) -> None:
    raise Terminated(signum)


@contextmanager
def raised() -> Iterator[None]:
    """For the life of a command: SIGTERM and SIGHUP raise Terminated (only the main thread
    may take signals; elsewhere nothing changes). The handlers before are put back."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise) for s in RAISED}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def exit_code(stop: KeyboardInterrupt) -> int:
    """130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP."""
    return 128 + getattr(stop, "signum", signal.SIGINT)


def named(stop: KeyboardInterrupt) -> str:
    """How the stop is told: "Ctrl-C", "SIGTERM", "SIGHUP"."""
    signum = getattr(stop, "signum", None)
    return "Ctrl-C" if signum is None else signal.Signals(signum).name
