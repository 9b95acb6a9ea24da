"""SDO access to the drives of one client: reads and writes by index, with counted retries.

canopen's own retries are turned off (``MAX_RETRIES = 1``) so that every retry is ours and
counted per node (``retries``); an abort is the drive's answer and never retried, a reply of
the wrong shape (stale, delayed or corrupted) is.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TypeVar

import can
import canopen
from canopen.objectdictionary import ObjectDictionaryError
from canopen.sdo import SdoAbortedError, SdoCommunicationError

from .errors import Cia402SdoError, Cia402SdoTimeoutError
from .od import sdo_variable

T = TypeVar("T")


class SdoAccess:
    """SDO reads and writes to ``nodes`` (by node id), ``attempts`` tries each of
    ``timeout`` s; ``eds_files`` names each node's dictionary in errors."""

    def __init__(self, nodes: Mapping[int, canopen.BaseNode402], eds_files: Mapping[int, Path],
                 timeout: float, attempts: int) -> None:
        self._nodes = nodes
        self._eds_files = eds_files
        self._attempts = attempts
        self.retries = {n: 0 for n in nodes}
        for node in nodes.values():
            node.sdo.RESPONSE_TIMEOUT = timeout  # instance override, canopen untouched
            node.sdo.MAX_RETRIES = 1  # retries are ours, so they are counted

    def call(self, nid: int, what: str, action: Callable[[], T]) -> T:
        """``action()`` (one SDO transfer), tried up to ``attempts`` times.

        Raises:
            Cia402SdoError: the drive aborted (its abort code kept), or the frame could not be sent.
            Cia402SdoTimeoutError: no usable reply in any attempt.
        """
        last: Exception | None = None
        for _ in range(self._attempts):
            try:
                return action()
            except SdoAbortedError as exc:
                raise Cia402SdoError(nid, f"{what}: drive aborted ({exc})", exc.code) from None
            except (SdoCommunicationError, struct.error, ObjectDictionaryError) as exc:
                # struct.error, ObjectDictionaryError: a reply of the wrong shape or size for
                # the object (a stale, delayed one, or a corrupted frame); retry.
                last = exc
                self.retries[nid] += 1
            except can.CanError as exc:
                raise Cia402SdoError(nid, f"{what}: CAN send failed ({exc})") from None
        raise Cia402SdoTimeoutError(nid, f"{what}: no SDO reply in {self._attempts} attempts "
                                         f"({last})")

    def variable(self, nid: int, index: int, subindex: int) -> canopen.sdo.SdoVariable:
        """The SDO accessor of one variable of the node's dictionary.

        Raises:
            Cia402SdoError: the dictionary has no such object (abort code 0x06020000).
        """
        try:
            return sdo_variable(self._nodes[nid].sdo, index, subindex)
        except KeyError:
            where = self._eds_files.get(nid, "ours")
            raise Cia402SdoError(nid, f"0x{index:04X}:{subindex} is not in the drive's object "
                                      f"dictionary ({where})", 0x06020000) from None

    def read(self, nid: int, index: int, subindex: int = 0) -> int:
        """The object's value as an integer, read now.

        Raises:
            Cia402SdoError, Cia402SdoTimeoutError: as ``call`` and ``variable``.
        """
        var = self.variable(nid, index, subindex)
        return int(self.call(nid, f"read 0x{index:04X}:{subindex}", lambda: var.raw))

    def write(self, nid: int, index: int, subindex: int, value: int) -> None:
        """Write ``value`` (encoded as the dictionary's type says).

        Raises:
            Cia402SdoError, Cia402SdoTimeoutError: as ``call`` and ``variable``.
        """
        var = self.variable(nid, index, subindex)

        def write() -> None:
            var.raw = value
        self.call(nid, f"write 0x{index:04X}:{subindex}", write)
