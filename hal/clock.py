"""Clocks that the HAL waits on.

Real backends wait in wall time; the simulator advances its physics instead of sleeping,
so one blocking-move implementation serves both.
"""

from __future__ import annotations

import threading
import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Seconds on a monotonic time base."""
        ...

    def sleep(self, seconds: float) -> None:
        """Let `seconds` pass on this clock."""
        ...


class WallClock:
    """The machine's monotonic clock."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        time.sleep(max(0.0, seconds))


class ManualClock:
    """A clock that moves only when told to: the one manual clock of the tests, the mocks and
    the emulators driven step by step (firmware_iface's emulators take it too).

    `now()` (or calling the clock, for an emulator that takes a plain time function) reads it;
    `advance(seconds)` moves it; `sleep(seconds)` moves it and runs the `on_sleep` callbacks,
    so a mock device can advance its own motion by exactly the time that passed. Safe to read
    from an emulator's thread while a test moves it.
    """

    def __init__(self, start: float = 0.0) -> None:
        self._now = float(start)
        self._lock = threading.Lock()
        self.on_sleep: list = []

    def now(self) -> float:
        with self._lock:
            return self._now

    def __call__(self) -> float:
        return self.now()

    def advance(self, seconds: float) -> None:
        """Move the clock on by `seconds`. Raises ValueError for a negative step: time does
        not go backwards."""
        if seconds < 0:
            raise ValueError("a clock cannot go backwards")
        with self._lock:
            self._now += seconds

    def sleep(self, seconds: float) -> None:
        seconds = max(0.0, seconds)
        self.advance(seconds)
        for callback in self.on_sleep:
            callback(seconds)
