"""The device lifecycle borrowed from ros2_control: unconfigured, inactive, active, closed.

Transitions are a table, so that a backend cannot invent its own order of start-up; the
hooks `_on_<transition>` are where a backend opens ports, enables torque and so on.
"""

from __future__ import annotations

from enum import Enum

from hal.errors import LifecycleError


class LifecycleState(str, Enum):
    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    CLOSED = "closed"


# transition name -> (states it may start from, state it ends in)
TRANSITIONS: dict[str, tuple[frozenset[LifecycleState], LifecycleState]] = {
    "configure": (frozenset({LifecycleState.UNCONFIGURED}), LifecycleState.INACTIVE),
    "activate": (frozenset({LifecycleState.INACTIVE}), LifecycleState.ACTIVE),
    "deactivate": (frozenset({LifecycleState.ACTIVE}), LifecycleState.INACTIVE),
    "close": (
        frozenset({LifecycleState.UNCONFIGURED, LifecycleState.INACTIVE, LifecycleState.ACTIVE}),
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
        getattr(self, f"_on_{name}")()
        self._state = target

    def configure(self) -> None:
        self._transition("configure")

    def activate(self) -> None:
        self._transition("activate")

    def deactivate(self) -> None:
        self._transition("deactivate")

    def close(self) -> None:
        self._transition("close")

    def require(self, *states: LifecycleState, action: str) -> None:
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

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
