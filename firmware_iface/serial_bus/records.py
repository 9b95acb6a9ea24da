"""What an emulated servo chain records for tests to look at, every log bounded.

An emulator serving a long run (or a fuzz campaign) must not grow without end, so each log
keeps its newest `maxlen` entries and counts what it has seen in all.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Generic, TypeVar, overload

T = TypeVar("T")

LOG_LIMIT = 100_000  # entries per log: a 30-episode serial-emu run writes about 40,000 goals


class BoundedLog(Generic[T]):
    """A deque of the newest `maxlen` entries that also slices like a list (tests take
    `log[count:]`, the entries after a point they noted) and counts every entry appended."""

    def __init__(self, maxlen: int = LOG_LIMIT, items: Iterable[T] = ()) -> None:
        if maxlen < 1:
            raise ValueError(f"a bounded log needs maxlen >= 1, got {maxlen}")
        self._items: deque[T] = deque(items, maxlen=maxlen)
        self.total = len(self._items)  # appended in all, including those the bound let go

    @property
    def maxlen(self) -> int:
        return self._items.maxlen or 0

    def append(self, item: T) -> None:
        self._items.append(item)
        self.total += 1

    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self) -> Iterator[T]:
        return iter(self._items)

    def __bool__(self) -> bool:
        return bool(self._items)

    @overload
    def __getitem__(self, index: int) -> T: ...
    @overload
    def __getitem__(self, index: slice) -> list[T]: ...
    def __getitem__(self, index: int | slice) -> T | list[T]:
        if isinstance(index, slice):
            return list(self._items)[index]
        return self._items[index]

    def __repr__(self) -> str:
        return f"BoundedLog({len(self)} of {self.total} kept, maxlen={self.maxlen})"


@dataclass(frozen=True)
class GoalRecord:
    """A goal position as it arrived on the wire, and what the servo made of it."""

    id: int
    received: int
    applied: int | None  # None: refused
    time: float


@dataclass(frozen=True)
class Refusal:
    """A write the servo refused with a status error, and why, in words."""

    id: int
    register: str
    value: int | None  # None: the bytes did not make a whole value (a length or access error)
    error: int  # the status error number it was answered with (0: the protocol has none)
    reason: str  # names the servo, the register and what is allowed
