"""Waiting on the drives: woken by every frame heard, not by polling a clock.

``FrameNews`` counts the frames canopen has decoded (SDO replies aside) and wakes whoever
waits; ``Waiter.wait`` looks at a condition again whenever a frame is heard, and at most
every ``look`` seconds for what no frame announces (a statusword read over SDO, a SYNC due
again, a heartbeat missed on the clock).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable

from . import codec
from .errors import Cia402TimeoutError


class FrameNews:
    """How many frames have been heard, and a condition to sleep on until the next one."""

    def __init__(self) -> None:
        self._news = threading.Condition()
        self.heard = 0

    def frame(self, can_id: int) -> None:
        """A received frame has been decoded: wake the waits. SDO replies do not count: a wait
        that reads over SDO has its reply in hand already, and would spin on its own replies."""
        if can_id & 0x780 == codec.SDO_TX_BASE:
            return
        with self._news:
            self.heard += 1
            self._news.notify_all()

    def until(self, heard: int, timeout: float) -> None:
        """Until a frame has been heard since the count was ``heard``, at most ``timeout`` s."""
        with self._news:
            self._news.wait_for(lambda: self.heard != heard, timeout)


class Waiter:
    """Waits of one client: ``check`` raises what the drives reported (it runs before every
    look), ``look_period(nids)`` says how long a wait on those drives may sleep unwoken."""

    def __init__(self, news: FrameNews, check: Callable[[], None],
                 look_period: Callable[[Iterable[int]], float], poll_interval: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.news = news
        self._check = check
        self.look_period = look_period
        self._poll = poll_interval
        self.clock = clock

    def wait(self, nid: int, done: Callable[[], bool], timeout: float, what: str,
             over_sdo: bool = False) -> None:
        """Until ``done()``, looking again whenever a frame is heard; ``over_sdo``: done reads
        over SDO, so no frame announces its answer and it is polled (``POLL_INTERVAL``).

        Raises:
            Cia402TimeoutError: not done within ``timeout`` s (naming ``what``), or whatever
                ``check`` or ``done`` raise.
        """
        deadline = self.clock() + timeout
        look = self._poll if over_sdo else self.look_period([nid])
        while True:
            heard = self.news.heard  # before looking: a reply landing meanwhile still wakes us
            self._check()
            if done():
                return
            now = self.clock()
            if now > deadline:
                raise Cia402TimeoutError(nid, f"no {what} within {timeout} s")
            self.news.until(heard, min(look, deadline - now))
