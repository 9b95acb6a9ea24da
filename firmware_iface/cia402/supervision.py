"""NMT and supervision of one client's drives: boot-up, heartbeats both ways, node guarding,
EMCY, and the queue of errors the drives reported.

The host's heartbeat comes from python-can's periodic sender, or, with ``manual=True``, from
``beat()`` calls on the ``now`` clock (a caller that steps simulated time beats on every
step). Drive heartbeats (or guard replies) are supervised on ``now`` as well. Every received
frame passes ``screen`` before canopen decodes it; errors found on the notifier's thread are
queued (``report``) and raised by the next ``check()``.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping
from typing import Any

import canopen
from canopen.emcy import EmcyError

from . import codec, ranges
from .errors import Cia402EmcyError, Cia402Error, Cia402FrameError, Cia402HeartbeatError, Cia402TimeoutError
from .logs import RecentLog
from .negotiation import DrivePlan
from .od import find_variable
from .sdo_access import SdoAccess
from .timing import Timing


class Supervision:
    """Boot-up, heartbeat or guarding, and error reports of the drives in ``nodes``."""

    def __init__(self, network: canopen.Network, nodes: Mapping[int, canopen.BaseNode402],
                 plans: Mapping[int, DrivePlan], sdo: SdoAccess, timing: Timing,
                 now: Callable[[], float], manual: bool, connected: Callable[[], bool]) -> None:
        self._network = network
        self._nodes = nodes
        self._plans = plans
        self._sdo = sdo
        self._timing = timing
        self.now = now
        self.manual = manual
        self._connected = connected
        self._next_beat: float | None = None
        self._host_heartbeat: Any = None
        self._guard_tasks: list[Any] = []
        self._last_heartbeat: dict[int, float] = {}
        self._nmt_state: dict[int, int] = {}
        self.supervised: set[int] = set()
        self._bootup = {n: threading.Event() for n in nodes}
        self._lock = threading.Lock()
        self._pending: list[Cia402Error] = []
        self.error_log: RecentLog[Cia402Error] = RecentLog()  # .total counts every one
        self.frame_errors = 0

    # -- NMT and bring-up ------------------------------------------------------------------------

    def reset_communication(self, nid: int) -> None:
        """NMT reset communication, then wait for the drive's boot-up message.

        Raises:
            Cia402TimeoutError: no boot-up within ``BOOTUP_TIMEOUT``.
        """
        self.supervised.discard(nid)
        self._bootup[nid].clear()
        self._nodes[nid].nmt.send_command(codec.NMT_RESET_COMMUNICATION)
        if not self._bootup[nid].wait(self._timing.BOOTUP_TIMEOUT):
            raise Cia402TimeoutError(nid, "no boot-up message after NMT reset communication")

    def configure(self, nid: int) -> None:
        """Heartbeat both ways where the drive has 0x1017 (and 0x1016), else node guarding:
        the drive answers our guard requests and guards its life on them. A value the drive's
        dictionary cannot hold is not written: that side of the supervision is left off and
        the plan's notes say why.

        Raises:
            Cia402SdoError, Cia402SdoTimeoutError: a write failed.
        """
        drive, t = self._plans[nid], self._timing
        dictionary = self._nodes[nid].object_dictionary

        def fits(index: int, sub: int, value: int, what: str) -> bool:
            why = ranges.why_not(find_variable(dictionary, index, sub), value)
            if why is not None:
                drive.notes[f"0x{index:04X}"] = f"{what} not set: {why}"
            return why is None
        if drive.supervision == "heartbeat":
            if not fits(0x1017, 0, t.DRIVE_HEARTBEAT_MS, "producer heartbeat time"):
                drive.supervision = "none"
                drive.notes["guard"] = "none: the drive's 0x1017 cannot hold the heartbeat period"
                return
            self._sdo.write(nid, 0x1017, 0, t.DRIVE_HEARTBEAT_MS)
            consumer = t.HOST_NODE_ID << 16 | t.CONSUMER_TIMEOUT_MS
            if drive.consumer and fits(0x1016, 1, consumer, "consumer heartbeat time (host 0x7F)"):
                self._sdo.write(nid, 0x1016, 1, consumer)
            elif drive.consumer:
                drive.consumer = False  # the drive does not watch the host: said in the notes
        elif drive.supervision == "guarding":
            guard_ms = max(1, round(t.HOST_HEARTBEAT_PERIOD * 1000))
            factor = max(2, math.ceil(t.CONSUMER_TIMEOUT_MS / guard_ms))
            if fits(0x100C, 0, guard_ms, "guard time") and fits(0x100D, 0, factor, "life time factor"):
                self._sdo.write(nid, 0x100C, 0, guard_ms)
                self._sdo.write(nid, 0x100D, 0, factor)
            else:
                drive.supervision = "none"
                drive.notes["guard"] = "none: node guarding values do not fit 0x100C/0x100D"

    def start(self, nid: int) -> None:
        """The drive is OPERATIONAL: supervise it from now (and guard it, if so planned)."""
        self._last_heartbeat[nid] = self.now()
        if self._plans[nid].supervision != "none":
            self.supervised.add(nid)
            if self._plans[nid].supervision == "guarding":
                self._start_guarding(nid)

    # -- the host's side -------------------------------------------------------------------------

    def _guarded(self) -> list[int]:
        return [nid for nid in self.supervised if self._plans[nid].supervision == "guarding"]

    def start_host_heartbeat(self) -> None:
        """The host's heartbeat, on python-can's periodic sender (or due for ``beat()``)."""
        if self.manual:
            if self._next_beat is None:
                self._next_beat = self.now()
        elif self._host_heartbeat is None:
            self._host_heartbeat = self._network.send_periodic(
                codec.HEARTBEAT_BASE + self._timing.HOST_NODE_ID, bytes([codec.NMT_OPERATIONAL]),
                self._timing.HOST_HEARTBEAT_PERIOD)

    def _start_guarding(self, nid: int) -> None:
        """Guard requests (remote frames) to a guarded drive, as often as our heartbeat; its
        replies are supervised as heartbeats are, and they keep its life guarding content."""
        if not self.manual:
            self._guard_tasks.append(self._network.send_periodic(
                codec.HEARTBEAT_BASE + nid, b"", self._timing.HOST_HEARTBEAT_PERIOD, remote=True))

    def stop_host_heartbeat(self) -> None:
        """Silence the host (the drives' heartbeat consumers and life guarding then fault them)."""
        self._next_beat = None
        for task in [self._host_heartbeat, *self._guard_tasks]:
            if task is not None:
                task.stop()
        self._host_heartbeat, self._guard_tasks = None, []

    def beat(self) -> None:
        """With ``manual``: send the host's heartbeat and the guard requests of guarded
        drives, if due on ``now``."""
        now = self.now()
        if self._connected() and self._next_beat is not None and now >= self._next_beat:
            self._network.send_message(codec.HEARTBEAT_BASE + self._timing.HOST_NODE_ID,
                                       bytes([codec.NMT_OPERATIONAL]))
            for nid in sorted(self._guarded()):
                self._network.send_message(codec.HEARTBEAT_BASE + nid, b"", remote=True)
            self._next_beat = now + self._timing.HOST_HEARTBEAT_PERIOD

    # -- what the drives send --------------------------------------------------------------------

    def sends(self, can_id: int) -> bool:
        """Whether ``can_id`` is one the host itself sends: NMT, its heartbeat, SDO requests
        and RPDOs to its nodes. Such a frame received is our own echo (python-can's
        udp_multicast delivers every frame to its sender too); canopen must not take an
        RPDO echo for a received PDO, or it calls the PDO periodic and stops sending it."""
        if can_id in (codec.NMT_COB_ID, codec.HEARTBEAT_BASE + self._timing.HOST_NODE_ID):
            return True
        base, nid = can_id & 0x780, codec.node_of(can_id)
        return nid in self._nodes and base in (0x200, 0x300, 0x400, 0x500, codec.SDO_RX_BASE)

    def screen(self, can_id: int, data: bytes) -> None:
        """Decode what canopen would (NMT, heartbeat, EMCY, SDO replies of our nodes) first.

        Raises:
            Cia402FrameError: the frame is malformed.
        """
        if can_id == codec.NMT_COB_ID:
            codec.decode_nmt(data)
            return
        base, nid = can_id & 0x780, codec.node_of(can_id)
        if nid not in self._nodes:
            return
        if base == codec.HEARTBEAT_BASE:
            self._on_heartbeat(nid, codec.decode_heartbeat(nid, data))
        elif base == codec.EMCY_BASE:
            codec.decode_emcy(nid, data)
        elif base == codec.SDO_TX_BASE:
            codec.check_sdo_length(nid, data)

    def _on_heartbeat(self, nid: int, state: int) -> None:
        self._last_heartbeat[nid] = self.now()
        previous = self._nmt_state.get(nid)
        self._nmt_state[nid] = state
        if state == codec.NMT_BOOTUP:
            self._bootup[nid].set()
        # Only a change away from a reported OPERATIONAL counts: a PRE-OPERATIONAL heartbeat
        # already in flight when the start command went out is not news.
        if nid in self.supervised and previous == codec.NMT_OPERATIONAL \
                and state != codec.NMT_OPERATIONAL:
            name = {0: "boot-up", 4: "STOPPED", 0x7F: "PRE-OPERATIONAL"}[state]
            self.report(Cia402HeartbeatError(nid, f"left OPERATIONAL: heartbeat says {name}"))

    def on_emcy(self, nid: int, entry: EmcyError) -> None:
        if entry.code & 0xFF00 == 0:
            return  # "error reset": the drive's own all-clear
        self.report(Cia402EmcyError(nid, entry.code, entry.register, entry.get_desc()))

    def heard_from(self, nid: int) -> bool:
        """Whether the drive's heartbeat is within ``HEARTBEAT_TIMEOUT`` (or not yet supervised)."""
        now = self.now()
        return now - self._last_heartbeat.get(nid, now) <= self._timing.HEARTBEAT_TIMEOUT

    # -- the error queue -------------------------------------------------------------------------

    def report(self, error: Cia402Error) -> None:
        """Queue an error for the next ``check()`` (and keep it in ``error_log``)."""
        with self._lock:
            self._pending.append(error)
            self.error_log.append(error)

    def count_frame_error(self, error: Cia402FrameError) -> None:
        # Transient: counted, never fatal; a drive that keeps sending garbage will miss its
        # heartbeat or set-point deadlines and fail loudly there.
        with self._lock:
            self.frame_errors += 1

    def check(self) -> None:
        """Raise the oldest unreported error (EMCY, NMT change) or a heartbeat loss.

        Raises:
            Cia402Error: the oldest one queued; Cia402HeartbeatError: a supervised drive silent
                longer than ``HEARTBEAT_TIMEOUT``.
        """
        with self._lock:
            if self._pending:
                raise self._pending.pop(0)
        now = self.now()
        for nid in sorted(self.supervised):
            age = now - self._last_heartbeat.get(nid, now)
            if age > self._timing.HEARTBEAT_TIMEOUT:
                raise Cia402HeartbeatError(
                    nid, f"no heartbeat for {age:.2f} s (tolerated {self._timing.HEARTBEAT_TIMEOUT} s)")

    def acknowledge(self, nid: int) -> None:
        """Forget the errors queued for ``nid`` (a fault reset clears them)."""
        with self._lock:
            self._pending = [e for e in self._pending if e.node_id != nid]
