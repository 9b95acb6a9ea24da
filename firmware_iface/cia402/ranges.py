"""Whether a value may be written to an object, judged from the drive's own dictionary: its
access, its data type's range and its LowLimit/HighLimit, before anything is sent."""

from __future__ import annotations

from canopen.objectdictionary import ODVariable

from .file_check import TYPES


def type_range(data_type: int | None) -> tuple[int, int] | None:
    """The integers CiA 301's data type holds (None: not an integer type)."""
    _, bits, signed = TYPES.get(data_type or 0, ("", 0, False))
    if not bits:
        return None
    return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)


def allowed(var: ODVariable) -> tuple[int | None, int | None]:
    """The range a write must fall in: the file's limits within the type's."""
    full = type_range(var.data_type)
    low = var.min if var.min is not None else (full[0] if full else None)
    high = var.max if var.max is not None else (full[1] if full else None)
    if full is not None:
        low = full[0] if low is None else max(low, full[0])
        high = full[1] if high is None else min(high, full[1])
    return low, high


def why_not(var: ODVariable | None, value: int) -> str | None:
    """None when ``value`` may be written to ``var``; else why not, in words."""
    if var is None:
        return "not in the drive's dictionary"
    if not var.writable:
        return f"access {var.access_type}"
    low, high = allowed(var)
    if (low is not None and value < low) or (high is not None and value > high):
        return f"{value} outside the file's range [{low}, {high}]"
    return None
