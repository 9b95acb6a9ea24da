"""The arm interface the learner sees, and the template every arm backend fills in.

`ArmInterface` is what the learner and the calibration wizard use of an arm: the backend
behind its safety layer (`hal.safety.SafeArm`), which is the only thing that clips. `Arm`
owns the cross-cutting work of a backend (lifecycle checks, held-joint supervision, no jump
on activation); a backend implements the small `_read_positions` / `_write_positions` /
`_stop` template, as python-can's backends implement `_recv_internal` and `send`. Below the
safety layer nothing clips: a backend refuses a target outside its limits.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from hal.clock import Clock, WallClock
from hal.errors import HeldJointError, UnsafeCommandError
from hal.lifecycle import Lifecycle, LifecycleState
from hal.spec import ArmSpec, JointLimits, SafetySpec
from hal.types import CommandResult, JointState


@dataclass(frozen=True)
class MoveResult:
    """Where a blocking move ended, and the target it really went for."""

    state: JointState
    target: CommandResult


@runtime_checkable
class ArmInterface(Protocol):
    """An arm as the learner and the wizard use it: a backend seen through its limits.

    Lifecycle and reads pass through to the backend; every motion (`command`, `move_to`) is
    clipped to `limits`, rate-limited and supervised (held joints, watchdog, e-stop latch).
    `Robot.arm` is typed with this, so a bare backend (an `Arm`) cannot be handed to the
    learner by mistake: it has no `move_to`, no `limit` and no latch.
    """

    @property
    def device_name(self) -> str: ...
    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def spec(self) -> ArmSpec: ...
    @property
    def limits(self) -> tuple[JointLimits, ...]: ...
    @property
    def safety(self) -> SafetySpec: ...
    @property
    def clock(self) -> Clock: ...
    @property
    def state(self) -> LifecycleState: ...
    @property
    def estop_latched(self) -> bool: ...
    @property
    def setpoint(self) -> np.ndarray | None: ...
    @property
    def trips(self) -> int: ...

    def identity(self) -> dict[str, str]:
        """What names this very arm (port or bus, ids, models, serials), by key. Raises nothing."""
        ...

    def negotiated(self) -> dict[str, str]:
        """What configure chose because of what the device has, by name (empty before
        configure). Raises nothing."""
        ...

    def configure(self) -> None:
        """UNCONFIGURED -> INACTIVE: open the device, check it, write its firmware limits.

        Raises LifecycleError (not unconfigured), DeviceFault (the device does not answer or
        is not the one configured; the arm is then in ERROR, made safe), ConfigError (a
        device the config cannot describe)."""
        ...

    def activate(self) -> None:
        """INACTIVE -> ACTIVE: power on, holding the arm where it is measured (nothing jumps).

        Raises LifecycleError (not inactive), EStopLatchedError (reset_estop first),
        UnsafeCommandError (a joint stands outside its limits beyond the arrival tolerance),
        HeldJointError, DeviceFault (a failure half-way leaves the arm in ERROR, made safe)."""
        ...

    def deactivate(self) -> None:
        """ACTIVE -> INACTIVE: stop and take power off; reads still work.

        Raises LifecycleError (not active), DeviceFault."""
        ...

    def close(self) -> None:
        """Any state -> CLOSED: power off and release the device; closing twice is harmless.

        Raises DeviceFault only when the release itself fails (the arm is CLOSED all the same)."""
        ...

    def reset(self) -> None:
        """ERROR -> UNCONFIGURED, after a failed transition; `configure` then starts afresh.

        Raises LifecycleError when the arm is not in ERROR."""
        ...

    def read(self) -> JointState:
        """The measured joint positions (rad) with the backend clock's timestamp (s).

        Raises LifecycleError (not inactive or active), DeviceFault."""
        ...

    def enable(self) -> None:
        """Power stage on without moving (torque holds where it stands).

        Raises LifecycleError (not inactive or active), DeviceFault."""
        ...

    def disable(self) -> None:
        """Stop and power stage off (the arm may be moved by hand).

        Raises LifecycleError (not inactive or active), DeviceFault."""
        ...

    def check_held(self, state: JointState | None = None) -> dict[str, float]:
        """The held joints' measured positions (rad) by name, from `state` or a fresh read.

        Raises HeldJointError (one left its hold position beyond the tolerance; the arm is
        e-stopped and latched), LifecycleError, DeviceFault."""
        ...

    def estop(self) -> None:
        """Stop now and latch: nothing moves until `reset_estop()` and `activate()`. Raises nothing
        for lifecycle reasons (an e-stop is always accepted)."""
        ...

    def reset_estop(self) -> None:
        """Clear the latch; the arm is left inactive and must be activated again.

        Raises DeviceFault (the device would not deactivate)."""
        ...

    def limit(self, positions: np.ndarray) -> CommandResult:
        """What `command(positions)` (rad, one per active joint) would send now, without
        sending it: clipped to `limits` and the rate limit.

        Raises UnsafeCommandError (wrong shape, NaN or infinity)."""
        ...

    def command(self, positions: np.ndarray) -> CommandResult:
        """Send one set-point (rad, one per active joint), clipped to `limits` and the rate
        limit; `clipped` in the result says whether it was. Does not wait for the motion.

        Raises LifecycleError (not active), EStopLatchedError, UnsafeCommandError (wrong shape,
        NaN or infinity), WatchdogError (the loop was silent too long), DeviceFault."""
        ...

    def move_to(self, positions: np.ndarray, timeout: float | None = None,
                tolerance: float | None = None) -> MoveResult:
        """Go to `positions` (rad) in rate-limited steps and wait until within `tolerance`
        (rad; default the safety spec's arrival tolerance) or `timeout` (s; default from the
        distance and the rate limit); held joints are checked on the way.

        Raises what `command` raises, HeldJointError, MoveTimeoutError (not there in time)."""
        ...

    def poll_watchdog(self) -> bool:
        """Trip the watchdog if the control loop has been silent too long in mid-motion;
        True when it tripped (the arm is then stopped and inactive). Raises DeviceFault."""
        ...


READABLE = (LifecycleState.INACTIVE, LifecycleState.ACTIVE)


class Arm(Lifecycle, ABC):
    """A set of active joints, and the held joints that must stay put."""

    def __init__(self, spec: ArmSpec, clock: Clock | None = None, name: str = "arm") -> None:
        super().__init__()
        self.spec = spec
        self.clock: Clock = clock or WallClock()
        self.device_name = name
        self._enabled = False
        self._hold: np.ndarray | None = None  # the set-point `activate(hold=...)` starts from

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

    def negotiated(self) -> dict[str, str]:
        """What configure chose because of what the device has (fast sync read or not, PDO or
        SDO, each absent optional object and its fallback), by name: recorded in the run's
        events and printed by `pointing devices --backend`. A simulated arm chose nothing."""
        return {}

    # --- template for backends -------------------------------------------------------
    @abstractmethod
    def _read_positions(self) -> tuple[np.ndarray, dict[str, float]]:
        """Measured active-joint positions (rad) and held-joint positions by name."""

    @abstractmethod
    def _write_positions(self, positions: np.ndarray) -> None:
        """Send position set-points (rad) for the active joints; must not block (a handshake
        the device needs is started here and finished by later reads). A target outside the
        backend's limits is refused with `UnsafeCommandError`, never clamped: clipping is the
        safety layer's."""

    @abstractmethod
    def _stop(self) -> None:
        """Stop all motion now (quick stop or torque hold at the present position)."""

    def _set_enabled(self, enabled: bool) -> None:
        """Switch the drives' power stage; backends without one need not override."""

    # --- public API ---------------------------------------------------------------------
    def activate(self, hold: np.ndarray | None = None) -> None:
        """Switch the drives on, holding the active joints at `hold` (rad) or, by default,
        where they are measured. The safety layer passes the measured position clipped to
        its limits, so that a joint standing a hair outside them (an overshoot at a limit)
        is held at the limit rather than refused by the backend."""
        if hold is not None:
            hold = self._checked(np.asarray(hold, dtype=float), "activation hold")
        self._hold = hold
        try:
            super().activate()
        finally:
            self._hold = None

    def read(self) -> JointState:
        self.require(*READABLE, action="read")
        positions, held = self._read_positions()
        return JointState(self.joint_names, positions, self.clock.now(), dict(held))

    def command(self, positions: np.ndarray) -> None:
        """Send set-points as they are. The safety layer is what clips; this only checks."""
        self.require(LifecycleState.ACTIVE, action="command")
        self._write_positions(self._checked(np.asarray(positions, dtype=float), "command"))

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
        self._write_positions(self._activation_target(positions))
        self.enable_on_activate()

    def _activation_target(self, measured: np.ndarray) -> np.ndarray:
        """What activation holds: the `hold` given to `activate`, else the measured position."""
        return measured if self._hold is None else self._hold.copy()

    def _refuse_outside_limits(self, positions: np.ndarray) -> None:
        """For a backend whose units are the spec's radians: a target outside the limits is
        refused. Compared exactly: the safety layer clips to these very floats, so a clipped
        target is equal to its limit, not a rounding away from it."""
        # Python floats, not numpy scalars: the same comparisons, at a fraction of the cost (every command).
        for name, lim, value in zip(self.joint_names, self.spec.limits, positions.tolist(), strict=True):
            if not lim.lower <= value <= lim.upper:
                raise UnsafeCommandError(
                    self.device_name,
                    f"{name} target {np.degrees(value):.4f} deg outside the limits "
                    f"[{np.degrees(lim.lower):.4f}, {np.degrees(lim.upper):.4f}] deg; refused, not "
                    "clipped (the safety layer clips)",
                )

    def _checked(self, target: np.ndarray, what: str) -> np.ndarray:
        if target.shape != (len(self.joint_names),):
            raise UnsafeCommandError(
                self.device_name,
                f"{what} needs {len(self.joint_names)} positions, got shape {target.shape}",
            )
        # Python floats: the same test as np.isfinite's, at a fraction of its per-call cost (every command).
        if not all(map(math.isfinite, target.tolist())):
            raise UnsafeCommandError(self.device_name, f"non-finite {what} refused: {target}")
        return target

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
