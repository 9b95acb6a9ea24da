"""`pointing emulate ...`: the firmware emulators as processes of their own.

A lab can point its own tools (the ROBOTIS or Feetech SDK, a CANopen monitor) or a second
`pointing` process at them, exactly as at the real chain or bus.
"""

from __future__ import annotations

import argparse
import errno
import os
import signal
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from firmware_iface.serial_bus.pty_server import PtyChainServer

DYNAMIXEL_IDS = (0, 252)  # 253 is reserved and 254 is the broadcast id (Protocol 2.0)
FEETECH_IDS = (0, 253)  # 254 is the broadcast id (the STS memory table)
CANOPEN_NODES = (1, 127)  # the node ids CANopen allows


def parse_ids(text: str, allowed: tuple[int, int] = DYNAMIXEL_IDS) -> tuple[int, ...]:
    """'1,2,3' or '1-6' or a mix: '1-3,7'; each id within `allowed`, none twice."""
    ids: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                low, high = (int(v) for v in part.split("-", 1))
                if high - low > allowed[1] - allowed[0]:
                    raise ValueError(f"{part} spans more ids than there are")
                ids.extend(range(low, high + 1))
            elif part:
                ids.append(int(part))
    except ValueError as exc:
        raise ValueError(f"ids are whole numbers like 1,2,3 or 1-6, got {text!r} ({exc})") from None
    if not ids or len(set(ids)) != len(ids):
        raise ValueError(f"ids must be distinct integers, got {text!r}")
    outside = [i for i in ids if not allowed[0] <= i <= allowed[1]]
    if outside:
        raise ValueError(f"ids must lie in [{allowed[0]}, {allowed[1]}], got {outside[0]}")
    return tuple(ids)


def parse_models(text: str | None, count: int) -> tuple[str, ...]:
    """'XM540-W270,XL430-W250,...' (one e-manual name per id) or one name for every id, as
    the models' canonical names; None: the XM430-W350. Raises ValueError naming what is wrong
    (an unknown name with the closest one and the names allowed)."""
    from firmware_iface.dynamixel.models import XM430_W350, by_name

    names = [n for n in (text or XM430_W350.name).split(",") if n.strip()]
    if len(names) == 1:
        names *= count
    if len(names) != count:
        raise ValueError(f"one model for every id or one per id: {count} ids, {len(names)} models")
    try:
        return tuple(by_name(n).name for n in names)
    except KeyError as exc:
        raise ValueError(exc.args[0]) from None


def _interrupt() -> threading.Event:
    """An event Ctrl-C or SIGTERM sets. Installed before the banner is printed: a caller that
    reads the banner and interrupts at once must find the handlers there, or the process dies
    of a KeyboardInterrupt (exit 130) without cleaning up."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def _link(target: str, link: Path | None) -> None:
    """`link` made a symbolic link to `target`. Only a stale link (to a terminal that is gone,
    as an emulator killed earlier leaves) is replaced: a link to something that exists may be a
    lab's adapter or another emulator, and is refused (FileExistsError naming it), as is a file."""
    if link is None:
        return
    if link.is_symlink() and not link.exists():
        link.unlink()
    elif link.is_symlink() or link.exists():
        what = f"a link to {os.readlink(link)}" if link.is_symlink() else "not a symbolic link"
        raise FileExistsError(errno.EEXIST, f"exists ({what}); not replacing it: remove it or pick another --link",
                              str(link))
    link.parent.mkdir(parents=True, exist_ok=True)
    os.symlink(target, link)


def _unlink_ours(target: str, link: Path | None) -> None:
    """Remove `link` if it still points at `target`: one replaced since is someone else's."""
    if link is not None and link.is_symlink() and os.readlink(link) == target:
        link.unlink()


def serve_dynamixel(ids: Sequence[int], link: Path | None, models: Sequence[str] | None = None) -> int:
    """A chain of `ids` (each of the model `models` names for it, XM430-W350 when None) on a
    pseudo-terminal (linked at `link`) until interrupted; a `link` that exists raises
    FileExistsError naming it."""
    from firmware_iface.dynamixel.emulator import DynamixelChainEmulator
    from firmware_iface.dynamixel.models import MODEL_NAMES

    specs = None if models is None else [MODEL_NAMES[name] for name in models]
    emulator = DynamixelChainEmulator(ids=ids, models=specs)
    kinds = ", ".join(dict.fromkeys(s.spec.name for s in emulator.servos))
    return _serve_chain(emulator, f"dynamixel chain {list(ids)} ({kinds})", link)


def serve_feetech(ids: Sequence[int], link: Path | None) -> int:
    """Emulated STS3215 servos `ids` on a pty (linked at `link`) until interrupted; a `link`
    that exists raises FileExistsError naming it."""
    from firmware_iface.feetech.emulator import FeetechChainEmulator

    return _serve_chain(FeetechChainEmulator(ids=ids), f"feetech STS3215 chain {list(ids)}", link)


def _serve_chain(emulator: PtyChainServer, what: str, link: Path | None) -> int:
    emulator.start()
    try:
        _link(emulator.port, link)
        where = f" (linked at {link})" if link else ""
        stop = _interrupt()
        print(f"{what} on {emulator.port}{where}; Ctrl-C stops", flush=True)
        stop.wait()
    finally:
        emulator.stop()
        _unlink_ours(emulator.port, link)
    return 0


def eds_file(text: str) -> Path:
    """An EDS/DCF file canopen can read (an argparse type: refused as a usage error, with why)."""
    from firmware_iface.cia402.errors import Cia402Error
    from firmware_iface.cia402.od import load

    try:
        load(text)
    except Cia402Error as exc:
        raise argparse.ArgumentTypeError(exc.what) from None
    return Path(text)


def serve_cia402(nodes: Sequence[int], interface: str, channel: str, eds: Path | None = None) -> int:
    """Emulated drives serving ``eds`` (an EDS/DCF file; ours when None) until interrupted;
    an unreadable file raises Cia402DictionaryError (a ValueError) naming it."""
    from firmware_iface.cia402.emulator import Cia402Emulator

    emulator = Cia402Emulator(nodes, interface=interface, channel=channel, eds=eds).start()
    try:
        served = f", serving {eds}" if eds is not None else ""
        stop = _interrupt()
        print(f"CiA 402 drives {list(nodes)} on {interface}:{channel}{served}; Ctrl-C stops", flush=True)
        stop.wait()
    finally:
        emulator.stop()
    return 0
