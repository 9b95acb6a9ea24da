"""SIGTERM and SIGHUP end a command the way Ctrl-C does, wherever it is.

Python raises KeyboardInterrupt for SIGINT and lets SIGTERM and SIGHUP kill the process at
once, so a `kill` or a closed terminal skipped everything Ctrl-C gets: the run's metrics
after an evaluation it stopped, the wizard's kept answers, the sweep's sweep.json, the one
line. Raised as a KeyboardInterrupt of their own, they take the same paths; the exit code
tells them apart (128 + the signal's number, as shells report it). The run's loop still
notes them and stops at the next tick boundary (`pointing.run.runner`).

A handler's exception is raised wherever the main thread is when the signal lands, and where
that is a finaliser (`__del__`, a weakref callback: garbage collected at any allocation)
Python prints it and drops it. The stop is therefore also left for the next wait on the
person (`hal.demonstrator.interrupt_person`): a prompt reached after a dropped stop raises it
instead of blocking on a terminal nobody will answer.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from hal.demonstrator import interrupt_person

RAISED = (signal.SIGTERM, signal.SIGHUP)


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived (`signum`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = signum


def _raised(stop: KeyboardInterrupt) -> None:
    interrupt_person(stop)  # raises it at once where a prompt waits; else kept for the next one
    raise stop


def _raise(signum: int, _frame: object) -> None:
    _raised(Terminated(signum))


def _interrupt(_signum: int, _frame: object) -> None:
    _raised(KeyboardInterrupt())


@contextmanager
def raised() -> Iterator[None]:
    """For the life of a command: SIGTERM and SIGHUP raise Terminated, and Ctrl-C its
    KeyboardInterrupt as before, each kept for the next prompt too (only the main thread may
    take signals; elsewhere nothing changes; a SIGINT ignored stays ignored). The handlers
    before are put back, and a stop not yet raised at a prompt is withdrawn."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    handlers: dict[int, Callable[[int, object], None]] = dict.fromkeys(RAISED, _raise)
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        handlers[signal.SIGINT] = _interrupt
    previous = {s: signal.signal(s, handler) for s, handler in handlers.items()}
    try:
        yield
    finally:
        interrupt_person(None)
        for s, handler in previous.items():
            signal.signal(s, handler)


def exit_code(stop: KeyboardInterrupt) -> int:
    """130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP."""
    return 128 + getattr(stop, "signum", signal.SIGINT)


def named(stop: KeyboardInterrupt) -> str:
    """How the stop is told: "Ctrl-C", "SIGTERM", "SIGHUP"."""
    signum = getattr(stop, "signum", None)
    return "Ctrl-C" if signum is None else signal.Signals(signum).name
