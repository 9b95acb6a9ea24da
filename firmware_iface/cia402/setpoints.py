"""The new-set-point handshake of profile position mode, one per drive.

A set-point is staged (target 0x607A) and announced by a rising controlword bit 4; the drive
acknowledges with statusword bit 12, and bit 4 is lowered again. ``post`` starts one without
waiting, queueing it behind one still in flight (only the latest queued is kept); ``advance``
moves a handshake on from what the drive last reported; ``blocking`` waits for the
acknowledge. A drive that does not acknowledge within ``SETPOINT_ACK_TIMEOUT`` (on
``clock``) has its bit lowered and a ``Cia402TimeoutError`` reported.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from .errors import Cia402Error, Cia402TimeoutError
from .statemachine import CONTROLWORD, CW_NEW_SETPOINT, SW_SETPOINT_ACK, Command
from .timing import Timing
from .waits import Waiter

CW_ENABLED = CONTROLWORD[Command.ENABLE_OPERATION]


class ProcessData(Protocol):
    """The three wire accesses a handshake needs (``PdoLink`` is one)."""

    def statusword(self, nid: int) -> int: ...

    def write_controlword(self, nid: int, word: int) -> None: ...

    def stage_target(self, nid: int, counts: int) -> None: ...


@dataclass
class SetpointHandshake:
    """One drive's new-set-point handshake while controlword bit 4 is up.

    ``counts`` went out with the rising bit at ``raised_at`` (on the handshakes' clock); the
    drive has not been seen acknowledging it yet. ``queued`` is a newer set-point asked for
    meanwhile: it replaces any older one queued and is sent once the drive acknowledges.
    """

    counts: int
    raised_at: float
    queued: int | None = None


class Setpoints:
    """The handshakes in flight, by node id (``handshakes``)."""

    def __init__(self, wire: ProcessData, waiter: Waiter, timing: Timing,
                 report: Callable[[Cia402Error], None], check: Callable[[], None],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._wire = wire
        self._waiter = waiter
        self._timing = timing
        self._report = report
        self._check = check
        self.clock = clock
        self.handshakes: dict[int, SetpointHandshake] = {}
        # The controlword that announces a set-point; `extra_bits` (e.g. bit 5, "change set
        # immediately") are chosen at configure, per drive.
        self.extra_bits: dict[int, int] = {}

    def forget(self, nid: int) -> None:
        """A controlword with bit 4 down went out (a state command): the handshake is over."""
        self.handshakes.pop(nid, None)

    def clear(self) -> None:
        self.handshakes.clear()

    def post(self, nid: int, counts: int) -> None:
        """Stage ``counts`` and raise bit 4, or queue it behind the handshake in flight.

        Raises:
            Cia402Error: a controlword or target could not be sent.
        """
        if nid in self.handshakes:
            self.advance(nid)  # it may have been acknowledged since the last look
        pending = self.handshakes.get(nid)
        if pending is None:
            self._raise(nid, counts)
        else:
            pending.queued = counts

    def _raise(self, nid: int, counts: int) -> None:
        self._wire.stage_target(nid, counts)
        # Bit 4 was lowered by the frame before (a handshake's end or a state command), so
        # this is a rising edge for the drive: CAN keeps one sender's frames in order.
        self._wire.write_controlword(nid, CW_ENABLED | CW_NEW_SETPOINT | self.extra_bits.get(nid, 0))
        self.handshakes[nid] = SetpointHandshake(counts, self.clock())

    def advance(self, nid: int) -> None:
        """An acknowledge lowers bit 4 and sends the queued set-point, if any; a handshake
        older than ``SETPOINT_ACK_TIMEOUT`` is ended and reported, never raised.

        Raises:
            Cia402Error: the statusword could not be read or a controlword sent.
        """
        pending = self.handshakes[nid]
        if self._wire.statusword(nid) & SW_SETPOINT_ACK:
            del self.handshakes[nid]
            self._wire.write_controlword(nid, CW_ENABLED)
            if pending.queued is not None:
                self._raise(nid, pending.queued)
            return
        waited = self.clock() - pending.raised_at
        if waited > self._timing.SETPOINT_ACK_TIMEOUT:
            del self.handshakes[nid]
            self._wire.write_controlword(nid, CW_ENABLED)  # ends the handshake either way
            self._report(Cia402TimeoutError(
                nid, f"no set-point acknowledge within {self._timing.SETPOINT_ACK_TIMEOUT} s (waited "
                     f"{waited:.3f} s for target {pending.counts} counts)"))

    def poll(self) -> None:
        """Move every handshake in flight on (``advance``), never waiting.

        Raises:
            Cia402Error: as ``advance``.
        """
        for nid in list(self.handshakes):
            self.advance(nid)

    def blocking(self, nid: int, counts: int) -> None:
        """``post``, then wait (woken by the drive's TPDO) until the drive has acknowledged.

        Raises:
            Cia402TimeoutError: no acknowledge in time; any error the drives reported meanwhile.
        """
        self.post(nid, counts)

        def acknowledged() -> bool:
            if nid in self.handshakes:
                self.advance(nid)
                self._check()  # a timeout advance has just reported ends the wait here
            return nid not in self.handshakes
        try:
            # Queued behind a handshake in flight, this one may take two acknowledges.
            self._waiter.wait(nid, acknowledged, 2 * self._timing.SETPOINT_ACK_TIMEOUT
                              + self._timing.POLL_INTERVAL, "set-point acknowledge")
        except Cia402Error:
            if self.handshakes.pop(nid, None) is not None:
                self._wire.write_controlword(nid, CW_ENABLED)  # ends the handshake either way
            raise
