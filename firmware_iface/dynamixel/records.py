"""What the emulated chain records for tests to look at (shared with the other serial buses)."""

from firmware_iface.serial_bus.records import LOG_LIMIT, BoundedLog, GoalRecord, Refusal

__all__ = ["LOG_LIMIT", "BoundedLog", "GoalRecord", "Refusal"]
