"""Seeded fault injection on the emulator's replies (shared with the other serial buses)."""

from firmware_iface.serial_bus.faults import LineFaults

__all__ = ["LineFaults"]
