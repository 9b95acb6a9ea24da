"""Progress told to a supervisor over the sd_notify protocol, when one listens.

systemd (`Type=notify` services), a lab's own supervisor script and the test suite learn
where a run is the same way: a datagram of `KEY=value` lines to the Unix socket named by
`NOTIFY_SOCKET` (a leading `@` names Linux's abstract namespace). Without the variable
nothing is sent; a supervisor that has gone away or stopped reading never fails or stalls the
run, so a message that cannot be sent at once is dropped.
"""

from __future__ import annotations

import os
import socket

__all__ = ["ENV", "notify"]

ENV = "NOTIFY_SOCKET"


def notify(**fields: object) -> None:
    """Send `fields` as `KEY=value` lines (keys as given, e.g. STATUS, READY, X_POINTING_STAGE)
    to `$NOTIFY_SOCKET`; nothing when it is unset. Raises nothing."""
    address = os.environ.get(ENV)
    if not address:
        return
    target = "\0" + address[1:] if address.startswith("@") else address
    message = "\n".join(f"{key}={value}" for key, value in fields.items()).encode("utf-8", "replace")
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC) as sock:
            # Never blocks: a supervisor that stopped reading must not stall the arm's loop.
            sock.sendto(message, socket.MSG_DONTWAIT, target)
    except OSError:
        pass
