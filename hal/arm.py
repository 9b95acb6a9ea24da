"""The arm interface the learner sees, and the template every arm backend fills in.

`Arm` owns the cross-cutting work (lifecycle checks, held-joint supervision, no jump on
activation); a backend implements the small `_read_positions` / `_write_positions` /
`_stop` template, as python-can's backends implement `_recv_internal` and `send`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from hal.clock import Clock, WallClock
from hal.errors import HeldJointError, UnsafeCommandError
from hal.lifecycle import Lifecycle, LifecycleState
from hal.spec import ArmSpec
from hal.types import JointState

READABLE = (LifecycleState.INACTIVE, LifecycleState.ACTIVE)


class Arm(Lifecycle, ABC):
    """A set of active joints, and the held joints that must stay put."""

    def __init__(self, spec: ArmSpec, clock: Clock | None = None, name: str = "arm") -> None:
        super().__init__()
        self.spec = spec
        self.clock: Clock = clock or WallClock()
        self.device_name = name
        self._enabled = False

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.spec.joint_names

    @property
    def enabled(self) -> bool:
        return self._enabled

    def identity(self) -> dict[str, str]:
        """What names this very arm (port or bus, ids, models, serials): a calibration made
        with one arm is refused on another. Backends that can read more, say more."""
        return {"arm": self.device_name}

    # --- template for backends -------------------------------------------------------
    @abstractmethod
    def _read_positions(self) -> tuple[np.ndarray, dict[str, float]]:
        """Measured active-joint positions (rad) and held-joint positions by name."""

    @abstractmethod
    def _write_positions(self, positions: np.ndarray) -> None:
        """Send position set-points (rad) for the active joints; must not block."""

    @abstractmethod
    def _stop(self) -> None:
        """Stop all motion now (quick stop or torque hold at the present position)."""

    def _set_enabled(self, enabled: bool) -> None:
        """Switch the drives' power stage; backends without one need not override."""

    # --- public API ---------------------------------------------------------------------
    def read(self) -> JointState:
        self.require(*READABLE, action="read")
        positions, held = self._read_positions()
        return JointState(self.joint_names, positions, self.clock.now(), dict(held))

    def command(self, positions: np.ndarray) -> None:
        """Send set-points as they are. The safety layer is what clips; this only checks."""
        self.require(LifecycleState.ACTIVE, action="command")
        target = np.asarray(positions, dtype=float)
        if target.shape != (len(self.joint_names),):
            raise UnsafeCommandError(
                self.device_name,
                f"command needs {len(self.joint_names)} positions, got shape {target.shape}",
            )
        if not np.all(np.isfinite(target)):
            raise UnsafeCommandError(self.device_name, f"non-finite command refused: {target}")
        self._write_positions(target)

    def enable(self) -> None:
        self.require(*READABLE, action="enable")
        self._set_enabled(True)
        self._enabled = True

    def disable(self) -> None:
        self.require(*READABLE, action="disable")
        self._stop()
        self._set_enabled(False)
        self._enabled = False

    def estop(self) -> None:
        """Stop now, whatever the state; never raises for lifecycle reasons."""
        if self.state in READABLE:
            self._stop()

    def check_held(self, tolerance: float, state: JointState | None = None) -> dict[str, float]:
        """Held joints' measured positions; raises when one has left its hold position."""
        held = (state or self.read()).held
        for name, hold in self.spec.held.items():
            if name not in held:
                raise HeldJointError(self.device_name, f"held joint {name} is not reported")
            if abs(held[name] - hold) > tolerance:
                raise HeldJointError(
                    self.device_name,
                    f"held joint {name} at {np.degrees(held[name]):.2f} deg, hold position "
                    f"{np.degrees(hold):.2f} deg, tolerance {np.degrees(tolerance):.2f} deg",
                )
        return dict(held)

    def _on_activate(self) -> None:
        # Start from where the arm is, so activation never makes it jump.
        positions, _ = self._read_positions()
        self._write_positions(positions)
        self.enable_on_activate()

    def enable_on_activate(self) -> None:
        self._set_enabled(True)
        self._enabled = True

    def _on_deactivate(self) -> None:
        self._stop()

    def _on_close(self) -> None:
        if self._enabled:
            self._stop()
            self._set_enabled(False)
            self._enabled = False
