"""A sweep stopped by a signal: noted while its runs go, not raised where it fell.

Raised (as `pointing.signals` does for the rest of a command), SIGINT, SIGTERM or SIGHUP
could land between a run's start and its being known, or between its record arriving and
its being kept: a run would go on unseen, or a finished one be missing from sweep.json.
Noted, it is acted on at the engine's next turn: the queue stops, each run under way is
told once, and the records of those that end, finished or stopped, still come (`engines`).
"""

from __future__ import annotations

import signal
import socket
import threading
from types import FrameType, TracebackType

from pointing import signals

STOPS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Stop:
    """For the life of a sweep's runs: the first of SIGINT, SIGTERM or SIGHUP (`signum`), and
    a descriptor that becomes readable when one comes, so a wait for the runs wakes at once.
    A second signal changes nothing: the runs are already stopping, and waiting for them is
    what keeps their records (kill -9 still ends the sweep at once, and its runs then stop on
    their own, `task.die_with_parent`). Outside the main thread, which alone takes signals,
    nothing is noted. The handlers before are put back."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._read, self._write = socket.socketpair()
        for end in (self._read, self._write):
            end.setblocking(False)  # set_wakeup_fd needs it; a full buffer only drops a wake-up byte
        self._previous: dict[int, signal._HANDLER] = {}
        self._previous_wakeup: int | None = None

    def __enter__(self) -> Stop:
        if threading.current_thread() is threading.main_thread():
            self._previous_wakeup = signal.set_wakeup_fd(self._write.fileno(), warn_on_full_buffer=False)
            self._previous = {s: signal.signal(s, self.note) for s in STOPS}
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        if self._previous_wakeup is not None:
            signal.set_wakeup_fd(self._previous_wakeup)
        self._read.close()
        self._write.close()

    def note(self, signum: int, _frame: FrameType | None = None) -> None:
        """The signal handler; from any thread, a stop asked for by other means."""
        if self.signum is None:
            self.signum = signum
        try:
            self._write.send(b"\0")  # the handler's own wake-up byte comes only from a signal
        except OSError:
            pass  # a full buffer already wakes the wait; a closed one has no wait left to wake

    def fileno(self) -> int:
        """Readable once a signal came (call `clear` then): for `multiprocessing.connection.wait`."""
        return self._read.fileno()

    def clear(self) -> None:
        try:
            while self._read.recv(4096):
                pass
        except BlockingIOError:
            pass

    def interrupt(self) -> KeyboardInterrupt | None:
        """The stop as `pointing.signals` raises it (for its `named` and `exit_code`); None
        while there is none."""
        if self.signum is None:
            return None
        return KeyboardInterrupt() if self.signum == signal.SIGINT else signals.Terminated(self.signum)
