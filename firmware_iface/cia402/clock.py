"""Clocks for the emulator: wall time, or (`hal.clock.ManualClock`, the one manual clock) time
that a test or the simulator advances."""

from __future__ import annotations

import time
from typing import Protocol

from hal.clock import ManualClock

__all__ = ["Clock", "ManualClock", "WallClock"]


class Clock(Protocol):
    def now(self) -> float:
        """Seconds on a monotonic scale."""
        ...


class WallClock:
    """``time.monotonic``; the emulator runs its own tick thread with it."""

    def now(self) -> float:
        return time.monotonic()
