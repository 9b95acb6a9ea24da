"""A person's terminal in the tests: one of our commands on a pseudo-terminal of its own."""

from __future__ import annotations

import sys
from typing import Any

import pexpect


def terminal(*args: str, **options: Any) -> pexpect.spawn:
    """`python -m pointing.cli ARGS` on a pseudo-terminal, read and typed into through
    pexpect (`options` go to `pexpect.spawn`). pexpect sleeps 50 ms before every send by
    default, for programs that switch echo off and drop what was typed too early; ours read
    lines from a terminal that keeps what is typed, so the tests type at once, as no test
    waits a fixed time (tests/timing.py): a lab session's hundred-odd keys were 8 s of it."""
    child = pexpect.spawn(sys.executable, ["-m", "pointing.cli", *args], **options)
    child.delaybeforesend = None
    return child
