"""Errors raised by the hardware abstraction layer.

Every error names the device it concerns so that a message read in a log is enough to
find the cable, servo or camera at fault.
"""

from __future__ import annotations


class HalError(RuntimeError):
    """Base of every error raised by the HAL and its backends."""

    def __init__(self, device: str, message: str) -> None:
        super().__init__(f"{device}: {message}")
        self.device = device
        self.message = message


class LifecycleError(HalError):
    """An operation was asked for in a lifecycle state that does not allow it."""


class UnsafeCommandError(HalError):
    """A command was refused outright (NaN, infinity, wrong size, or, below the safety layer,
    a target outside the limits); nothing was sent."""


class NotEnabledError(HalError):
    """A command reached an arm whose drives are stopped or switched off; nothing was sent.

    Writes never switch drives on: `enable()` or `activate()` does, from where the arm stands.
    """


class EStopLatchedError(HalError):
    """The e-stop is latched; it must be reset explicitly before the arm moves again."""


class WatchdogError(HalError):
    """The control loop stalled past the watchdog timeout and the arm was stopped."""


class HeldJointError(HalError):
    """A joint that must be held has moved away from its hold position."""


class MoveTimeoutError(HalError):
    """A blocking move did not arrive within its tolerance before the timeout."""


class DeviceFault(HalError):
    """The device itself reported a fault or stopped answering (bus, drive, camera)."""


class StaleFrameError(HalError):
    """The newest frame is older than the caller allows."""
