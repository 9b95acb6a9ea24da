"""The request/retry engine of a serial servo client, whatever the protocol's packets.

One request is sent, its status packet(s) awaited (one per servo; a sync read's arrive in the
order the servos were listed), and what a retry may cure (a lost or garbled reply) retried and
counted in `ClientStats`. A protocol's client subclasses `BusClient` and says how a decoded
packet is accepted (`_accept`) and how an alert in a reply is raised (`_raise_alert`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, ClassVar, Generic, Protocol, Self, TypedDict, TypeVar

import serial

from .errors import BusError, ChecksumError, PacketError, ReplySkipped, ResponseTimeout, TransientError


@dataclass
class ClientStats:
    """Counters of what went wrong on the line; retried errors are counted, not fatal."""

    requests: int = 0
    retries: int = 0
    timeouts: int = 0  # lost replies: waited out, or skipped (below)
    skipped_replies: int = 0  # of those, seen lost at once: a later servo of a sync read answered
    checksum_errors: int = 0
    packet_errors: int = 0
    status_errors: int = 0  # what a servo refused (a protocol's refusal error)
    failures: int = 0  # requests that ran out of retries
    merged_sync_reads: int = 0  # sync reads completed from the replies of several attempts
    late_bytes: int = 0  # of replies that came after their request had timed out, discarded

    def count(self, error: BusError) -> None:
        if isinstance(error, ResponseTimeout):
            self.timeouts += 1
            self.skipped_replies += isinstance(error, ReplySkipped)
        elif isinstance(error, ChecksumError):
            self.checksum_errors += 1
        elif isinstance(error, PacketError):
            self.packet_errors += 1
        else:
            self.status_errors += 1


class Reply(Protocol):
    """A decoded status packet, as any protocol's client keeps it."""

    id: int

    @property
    def alert(self) -> bool: ...


class Decoder(Protocol):
    """A protocol's streaming packet decoder (feed bytes, iterate packets)."""

    def feed(self, data: bytes) -> None: ...
    def clear(self) -> None: ...
    def __iter__(self) -> Iterator[Any]: ...


@dataclass
class Pending:
    """What one request waits for: these ids, each with a status of this many bytes; `in_order`
    when they answer one after the other in the order listed (a sync read), `fast` when they
    all answer in one status packet from the broadcast id (Dynamixel's fast sync read)."""

    ids: list[int]
    length: int | None  # None: any parameter length is accepted (ping, write)
    in_order: bool = False
    fast: bool = False
    replies: dict[int, Any] = field(default_factory=dict)


SpecT = TypeVar("SpecT")


class ClientOptions(TypedDict, total=False):
    """`BusClient`'s keyword arguments, for a subclass whose constructor adds to it."""

    baudrate: int | None
    timeout_s: float | None
    retries: int | None
    spec: Any
    open_port: Callable[..., Any]


class BusClient(Generic[SpecT]):
    """One serial port, one request at a time, retries counted.

    A protocol's client says its packets' `decoder` and its servos' `default_spec` (the model
    a servo is taken for until it says otherwise) as class attributes, and shares this
    constructor: `url` (a port, or any URL pyserial opens), `baudrate` (bit/s; the class's
    when None), `timeout_s` and `retries` (the class's when None), `spec` (`default_spec`
    when None) and `open_port` (pyserial's `serial_for_url`, or a test's port).

    `timeout_s` and `retries` are class attributes so tests (and slow bridges) can change
    them for every client of a protocol at once; instances may override them in the
    constructor. Every request also takes `retries=` for that one call (a stop that must not
    wait out a dead line asks for none), which leaves the client's own setting alone.
    `refusals` are the protocol's errors for what a servo refused: counted, retried only when
    the error says it is `transient`.
    """

    timeout_s: float = 0.1
    retries: int = 2
    baudrate: ClassVar[int] = 57600
    refusals: ClassVar[tuple[type[BusError], ...]] = ()
    decoder: ClassVar[type[Decoder]]
    default_spec: ClassVar[Any]

    def __init__(
        self,
        url: str,
        *,
        baudrate: int | None = None,
        timeout_s: float | None = None,
        retries: int | None = None,
        spec: SpecT | None = None,
        open_port: Callable[..., Any] = serial.serial_for_url,
    ) -> None:
        self.spec: SpecT = self.default_spec if spec is None else spec
        if timeout_s is not None:
            self.timeout_s = timeout_s
        if retries is not None:
            self.retries = retries
        self.url = url
        self.stats = ClientStats()
        self._decoder = self.decoder()
        self._port = open_port(url, baudrate=baudrate or self.baudrate, timeout=self.timeout_s)
        self._late_reply_possible = False  # a request timed out: its reply may still be on its way

    def close(self) -> None:
        self._port.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- hooks of a protocol ---------------------------------------------------------------

    def _accept(self, packet: Any, pending: Pending) -> None:
        """Take `packet` into `pending.replies` if it answers the request; raise what it reports."""
        raise NotImplementedError

    def _raise_alert(self, reply: Any) -> None:
        """Raise the `HardwareAlert` a reply with its alert set stands for."""
        raise NotImplementedError

    # --- the transaction ---------------------------------------------------------------------

    def _request(
        self, frame: bytes, ids: list[int], length: int | None, *, allow_alert: bool = False,
        in_order: bool = False, fast: bool = False, retries: int | None = None,
    ) -> dict[int, Any]:
        """One request and its replies, retried `retries` times (the client's `retries` when
        None) on what a retry may cure.

        Raises:
            ValueError: `retries` is negative.
            TransientError: still lost or garbled after the retries.
            HardwareAlert: a reply carries the alert and `allow_alert` is off.
            BusError: one of `refusals`, what a servo refused.
        """
        retries = self.retries if retries is None else retries
        if retries < 0:
            raise ValueError(f"retries must be >= 0, got {retries}")
        self.stats.requests += 1
        kept: dict[int, Any] = {}  # a sync read's replies from its failed attempts
        if self._late_reply_possible:
            # A request before this one timed out, and a reply to it may still be under way:
            # two reads of one size from one servo have replies alike, so one arriving after
            # this request went out would answer it (an attempt may take its own request's
            # earlier attempt's reply: it says the same). A retry goes out a timeout after the
            # attempt before it, so its reply comes up to a timeout after that one's: the line
            # must stay quiet for two before a new request.
            self._drain()
        caught: tuple[type[BusError], ...] = (TransientError, *self.refusals)
        for attempt in range(retries + 1):
            pending = Pending(ids, length, in_order, fast)
            try:
                replies = self._exchange(frame, pending)
                break
            except caught as error:
                self.stats.count(error)
                if in_order and isinstance(error, TransientError):
                    # Each servo's newest reply counts, whichever attempt brought it.
                    kept.update(pending.replies)
                    if all(i in kept for i in ids):
                        self.stats.merged_sync_reads += 1
                        replies = {i: kept[i] for i in ids}
                        break
                retriable = isinstance(error, TransientError) or getattr(error, "transient", False)
                if not retriable or attempt == retries:
                    self.stats.failures += 1
                    raise
                self.stats.retries += 1
        for reply in replies.values():
            if reply.alert and not allow_alert:
                self._raise_alert(reply)
        return replies

    def _send(self, frame: bytes) -> None:
        # A late reply to an earlier request must not be taken for this one's.
        self._port.reset_input_buffer()
        self._decoder.clear()
        self._port.write(frame)
        self._port.flush()

    def _drain(self) -> None:
        self._port.timeout = 2 * self.timeout_s
        while late := self._port.read(max(1, self._port.in_waiting)):
            self.stats.late_bytes += len(late)
        self._late_reply_possible = False

    def _exchange(self, frame: bytes, pending: Pending) -> dict[int, Any]:
        self._send(frame)
        deadline = time.monotonic() + self.timeout_s
        failed: TransientError | None = None  # of a sync read: raised once the last servo had its turn
        while True:
            try:
                for packet in self._decoder:
                    self._accept(packet, pending)
                    if len(pending.replies) == len(pending.ids):
                        return pending.replies
            except TransientError as error:
                if not pending.in_order:
                    raise
                # The rest of the reply train is still read, so that none of it is taken for a
                # reply to the retry.
                failed = failed or error
            if pending.in_order and pending.ids[-1] in pending.replies:
                missing = [i for i in pending.ids if i not in pending.replies]
                raise failed or ReplySkipped(missing, pending.ids[-1], self.timeout_s)
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self._late_reply_possible = True
                if failed is not None:
                    raise failed
                missing = [i for i in pending.ids if i not in pending.replies]
                raise ResponseTimeout(missing[0] if len(missing) == 1 else None, self.timeout_s)
            self._port.timeout = remaining
            chunk = self._port.read(max(1, self._port.in_waiting))
            self._decoder.feed(chunk)
