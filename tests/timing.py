"""Time in the tests, from one knob.

No test waits a fixed time or bounds an elapsed one: each waits for its event. Where a wait
needs a bound all the same (a thread that never answers must fail the test, not hang it), it
is `BACKSTOP_S`; where a protocol's own real-time timeout must stay real (an emulated drive's
heartbeat), it is `scaled(seconds)`. `POINTING_TEST_TIME_SCALE` (default 1) stretches both
on a machine slower or busier than any seen.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable

SCALE = float(os.environ.get("POINTING_TEST_TIME_SCALE", "1"))
BACKSTOP_S = 600.0 * SCALE


def scaled(seconds: float) -> float:
    """`seconds` of a real-time timeout, stretched by the knob."""
    return seconds * SCALE


def wait_until(predicate: Callable[[], bool], backstop_s: float = BACKSTOP_S, poll_s: float = 0.005,
               changed: threading.Condition | None = None) -> bool:
    """True once another thread or process has made `predicate` true; False only at the
    backstop. With `changed`, the condition the code under test notifies when its state
    changes, it waits on that event; without one (a process, a thread that publishes none)
    it looks every `poll_s`, which is how often the state is read, not a wait for time."""
    if changed is not None:
        with changed:
            return changed.wait_for(predicate, backstop_s)
    deadline = time.monotonic() + backstop_s
    while not predicate():
        if time.monotonic() >= deadline:
            return False
        time.sleep(poll_s)
    return True
