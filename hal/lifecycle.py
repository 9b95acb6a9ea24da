"""The device lifecycle borrowed from ros2_control: unconfigured, inactive, active, closed,
and the error state a failed transition ends in.

Transitions are a table, so that a backend cannot invent its own order of start-up; the
hooks `_on_<transition>` are where a backend opens ports, enables torque and so on. A hook
that raises (a drive that refuses to enable half-way through the arm, Ctrl-C during
bring-up) leaves the device in ERROR after `_on_error` has made it safe: by default the
backend's own close hook, which stops it, takes power or torque off and releases its port.
Only `reset` leaves ERROR, for UNCONFIGURED, from which `configure` starts afresh (ros2_control's
`on_error` and `cleanup`). A failing `close` still ends CLOSED: there is nothing left to try.
"""

from __future__ import annotations

import logging
from enum import Enum

from hal.errors import LifecycleError

log = logging.getLogger(__name__)


class LifecycleState(str, Enum):
    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    CLOSED = "closed"
    ERROR = "error"  # a transition failed; the device was made safe; only reset() leaves it


# transition name -> (states it may start from, state it ends in)
TRANSITIONS: dict[str, tuple[frozenset[LifecycleState], LifecycleState]] = {
    "configure": (frozenset({LifecycleState.UNCONFIGURED}), LifecycleState.INACTIVE),
    "activate": (frozenset({LifecycleState.INACTIVE}), LifecycleState.ACTIVE),
    "deactivate": (frozenset({LifecycleState.ACTIVE}), LifecycleState.INACTIVE),
    "reset": (frozenset({LifecycleState.ERROR}), LifecycleState.UNCONFIGURED),
    "close": (
        frozenset({LifecycleState.UNCONFIGURED, LifecycleState.INACTIVE, LifecycleState.ACTIVE,
                   LifecycleState.ERROR}),
        LifecycleState.CLOSED,
    ),
}


class Lifecycle:
    """Mixin holding the lifecycle state of one device called `device_name`."""

    device_name: str = "device"

    def __init__(self) -> None:
        self._state = LifecycleState.UNCONFIGURED

    @property
    def state(self) -> LifecycleState:
        return self._state

    def _transition(self, name: str) -> None:
        sources, target = TRANSITIONS[name]
        if self._state is LifecycleState.CLOSED and name == "close":
            return  # closing twice is harmless, as with files
        if self._state not in sources:
            raise LifecycleError(
                self.device_name,
                f"cannot {name} while {self._state.value} "
                f"(allowed from: {', '.join(sorted(s.value for s in sources))})",
            )
        try:
            getattr(self, f"_on_{name}")()
        except BaseException:
            if name == "close":
                self._state = LifecycleState.CLOSED
            else:
                self._fail(name)
            raise
        self._state = target

    def _fail(self, transition: str) -> None:
        self._state = LifecycleState.ERROR
        try:
            self._on_error()
        except Exception:  # the transition's own error is the one to report
            log.exception("%s: making the device safe after a failed %s also failed", self.device_name, transition)

    def configure(self) -> None:
        """UNCONFIGURED -> INACTIVE. Raises LifecycleError (another state) and what the
        device's hook raises (the device is then in ERROR, made safe)."""
        self._transition("configure")

    def activate(self) -> None:
        """INACTIVE -> ACTIVE. Raises LifecycleError (another state) and what the device's
        hook raises (the device is then in ERROR, made safe)."""
        self._transition("activate")

    def deactivate(self) -> None:
        """ACTIVE -> INACTIVE. Raises LifecycleError (another state) and what the device's
        hook raises (the device is then in ERROR, made safe)."""
        self._transition("deactivate")

    def close(self) -> None:
        """Any state -> CLOSED; a second close does nothing. Raises what the device's hook
        raises (the device is CLOSED all the same)."""
        self._transition("close")

    def reset(self) -> None:
        """Leave ERROR for UNCONFIGURED; `configure` then starts afresh.

        Raises LifecycleError when the device is not in ERROR."""
        self._transition("reset")

    def require(self, *states: LifecycleState, action: str) -> None:
        """Refuse `action` unless the device is in one of `states`. Raises LifecycleError."""
        if self._state not in states:
            raise LifecycleError(
                self.device_name,
                f"cannot {action} while {self._state.value} "
                f"(needs: {', '.join(s.value for s in states)})",
            )

    # Hooks: backends override the ones they need.
    def _on_configure(self) -> None:
        pass

    def _on_activate(self) -> None:
        pass

    def _on_deactivate(self) -> None:
        pass

    def _on_close(self) -> None:
        pass

    def _on_error(self) -> None:
        """Make the device safe after a failed transition: its close hook by default."""
        self._on_close()

    def _on_reset(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
