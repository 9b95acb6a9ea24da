"""Writes that matter are atomic: a temporary file beside the target, fsync, rename.

A crash at any moment leaves either the old file or the new one, never half of either.
Used for checkpoints, metrics, calibration files and pictures.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


def atomic_write(path: Path, write: Callable[[IO[bytes]], object], *, make_parent: bool = True) -> None:
    """`write` the file at `path` through a temporary file beside it. Raises OSError naming the
    file; FileNotFoundError when its directory is missing and `make_parent` is False (a run's
    files: a directory deleted under a run must not come back holding one of them)."""
    path = Path(path)
    if make_parent:
        path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if exc.filename is not None:
            raise
        # A write that fails (a full disk, a file-size limit) names no file: this one is meant.
        raise OSError(exc.errno, exc.strerror, str(path)) from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def atomic_write_bytes(path: Path, data: bytes, *, make_parent: bool = True) -> None:
    atomic_write(path, lambda handle: handle.write(data), make_parent=make_parent)


def atomic_write_text(path: Path, text: str, *, make_parent: bool = True) -> None:
    atomic_write_bytes(path, text.encode("utf-8"), make_parent=make_parent)


def atomic_write_png(path: Path, image: Any) -> Path:
    """A BGR or grey image as a PNG at `path`; ValueError when it cannot be encoded."""
    import cv2  # only the writers of pictures need OpenCV

    ok, data = cv2.imencode(".png", image)
    if not ok:
        raise ValueError(f"{path}: cannot encode an image of shape {getattr(image, 'shape', '?')} as PNG")
    atomic_write_bytes(Path(path), data.tobytes())
    return Path(path)


def atomic_write_json(path: Path, value: Any, *, make_parent: bool = True) -> None:
    atomic_write_text(path, json.dumps(value, indent=2, sort_keys=True) + "\n", make_parent=make_parent)


def _fsync_dir(directory: Path) -> None:
    # The rename itself is durable only once the directory entry is on disk.
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
