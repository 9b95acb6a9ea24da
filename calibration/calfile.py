"""Reading and writing calibration files: TOML, validated, hashed, never silently replaced.

The hash covers every field but itself, in a canonical JSON form, so the same calibration has
the same hash whatever the TOML's layout. A file whose content no longer matches its hash was
edited by hand; it is refused until `pointing calibrate --check FILE --rehash` has re-tested it
against the setup. Saving over an existing file first moves the old one aside, named by its
own creation time.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from datetime import UTC, datetime
from pathlib import Path

import tomli_w

from calibration.schema import Calibration
from hal.config_schema import ConfigError, read_toml, validate
from hal.files import atomic_write_text

HEADER = "# calibration.toml: written by `pointing calibrate`; edit with the wizard, not by hand.\n"


def content_hash(calibration: Calibration) -> str:
    data = calibration.model_dump(mode="json", exclude={"sha256"}, exclude_none=True)
    canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def sealed(calibration: Calibration) -> Calibration:
    """The calibration with its hash set to its content."""
    return calibration.model_copy(update={"sha256": content_hash(calibration)})


def now_utc() -> str:
    return datetime.now(UTC).replace(microsecond=0).isoformat()


def read(path: Path, check_hash: bool = True) -> Calibration:
    """A validated calibration; ConfigError naming the file and the field otherwise."""
    source = str(path)
    data = read_toml(Path(path))
    calibration = validate(Calibration, data, source)
    if check_hash and calibration.sha256 != content_hash(calibration):
        raise ConfigError(source, "sha256", "does not match the content: the file was edited by hand; "
                          "`pointing calibrate --check FILE --rehash` re-tests it and seals it again")
    return calibration


def write(path: Path, calibration: Calibration) -> Path | None:
    """Seal and write `calibration` atomically; an existing file is kept beside it first.

    Returns where the previous file went, or None when there was none.
    """
    path = Path(path)
    kept = None
    if path.exists():
        kept = _previous_name(path)
        path.rename(kept)
    data = sealed(calibration).model_dump(mode="json", exclude_none=True)
    atomic_write_text(path, HEADER + tomli_w.dumps(data))
    return kept


def _previous_name(path: Path) -> Path:
    """`calibration.2026-12-13T16-40-00.toml`: the old file under its own time, never overwritten."""
    try:
        stamp = tomllib.loads(path.read_text(encoding="utf-8")).get("created", "")
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        stamp = ""
    if not isinstance(stamp, str) or not stamp:
        stamp = datetime.fromtimestamp(path.stat().st_mtime, UTC).isoformat()
    stamp = "".join(c if c.isalnum() or c in "-" else "-" for c in stamp.split("+")[0])
    candidate = path.with_name(f"{path.stem}.{stamp}{path.suffix}")
    n = 1
    while candidate.exists():
        candidate = path.with_name(f"{path.stem}.{stamp}.{n}{path.suffix}")
        n += 1
    return candidate
