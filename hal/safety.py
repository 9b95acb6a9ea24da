"""The safety layer that wraps every arm backend.

Whatever the learner asks, what reaches the backend is finite, inside the calibrated
limits and no faster than the rate limit. A clipped command says so. The e-stop latches
until it is reset explicitly, and a watchdog stops the arm when the control loop stalls in
the middle of a motion.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from hal.arm import Arm, MoveResult
from hal.clock import Clock
from hal.errors import (
    EStopLatchedError,
    HeldJointError,
    MoveTimeoutError,
    UnsafeCommandError,
    WatchdogError,
)
from hal.homing import Homeable
from hal.lifecycle import LifecycleState
from hal.spec import ArmSpec, SafetySpec
from hal.types import CommandResult, JointState, frozen

__all__ = ["Motion", "MoveResult", "Observer", "SafeArm"]

Observer = Callable[[JointState | CommandResult], None]
"""Told of every joint state read and every command sent, in order, from inside the lock."""

_Seen = TypeVar("_Seen", JointState, CommandResult)


@dataclass(frozen=True)
class Motion:
    """What the next rate-limited step depends on: the set-point last sent (rad) and when it
    was sent (s, on the arm's clock). A run that stops in mid-course keeps it, so that its
    resume takes the very step the uninterrupted run would have taken (`restore_motion`)."""

    setpoint: tuple[float, ...]
    sent_at: float


class SafeArm:
    """An `Arm` seen through its limits: the `ArmInterface` every backend is used through.
    Lifecycle and reads pass through to the backend; this is the one place that clips."""

    def __init__(self, arm: Arm, safety: SafetySpec, *, watchdog_thread: bool = False) -> None:
        self.arm = arm
        self.safety = safety
        self.limits = arm.spec.limits
        # The limits' bounds as arrays, made once: the control loop clips with them every cycle.
        self._low = np.array([lim.lower for lim in self.limits])
        self._high = np.array([lim.upper for lim in self.limits])
        self._low_list, self._high_list = self._low.tolist(), self._high.tolist()
        self._lock = threading.RLock()
        self._setpoint: np.ndarray | None = None
        self._last_sent_time = 0.0
        self._estop_latched = False
        self._watchdog_armed = False
        self._watchdog_reason: str | None = None
        self._watchdog_stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.trips = 0
        # Whoever wants the joint trace (a recorder, a plot); the layer knows nothing of them.
        self.observer: Observer | None = None
        if watchdog_thread:
            self._thread = threading.Thread(target=self._watch, name="arm-watchdog", daemon=True)
            self._thread.start()

    # --- passthrough ----------------------------------------------------------------
    @property
    def device_name(self) -> str:
        return self.arm.device_name

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.arm.joint_names

    def identity(self) -> dict[str, str]:
        return self.arm.identity()

    @property
    def spec(self) -> ArmSpec:
        return self.arm.spec

    @property
    def clock(self) -> Clock:
        """The clock the backend runs on (simulated time in a simulation)."""
        return self.arm.clock

    @property
    def state(self) -> LifecycleState:
        return self.arm.state

    @property
    def estop_latched(self) -> bool:
        return self._estop_latched

    @property
    def setpoint(self) -> np.ndarray | None:
        return None if self._setpoint is None else self._setpoint.copy()

    def configure(self) -> None:
        with self._lock:
            self.arm.configure()

    def activate(self) -> None:
        with self._lock:
            if self._estop_latched:
                raise EStopLatchedError(self.device_name, "e-stop latched; reset_estop() first")
            measured = self.arm.read().positions if self.arm.state is LifecycleState.INACTIVE else None
            hold = None
            if measured is not None:
                self._refuse_outside_limits(measured)
                # The backend refuses a target outside the limits, and a joint may stand a
                # hair outside them (inside the slack above): it is held at the limit.
                hold = np.clip(measured, *self._bounds())
            self.arm.activate(hold=hold)
            self._seed()

    def deactivate(self) -> None:
        with self._lock:
            self.arm.deactivate()
            self._watchdog_armed = False

    def reset(self) -> None:
        """Leave the error state a failed transition left the backend in, for UNCONFIGURED
        (configure and activate again). The e-stop latch is not touched: `reset_estop` is
        its own act. Raises LifecycleError when the backend is not in ERROR."""
        with self._lock:
            self.arm.reset()
            self._watchdog_armed = False

    def motion(self) -> Motion | None:
        """The motion state now (None before the first activation)."""
        with self._lock:
            if self._setpoint is None:
                return None
            return Motion(tuple(float(v) for v in self._setpoint), float(self._last_sent_time))

    def restore_motion(self, motion: Motion) -> bool:
        """Put back a motion state `motion()` gave, right after `activate()`, so that the next
        step is the one the arm would have taken had it never stopped. Only when the arm
        stands where that set-point holds it (within the arrival tolerance, every joint) and
        the set-point is inside the limits: an arm that was moved meanwhile stays seeded from
        where it is, as activation left it, and nothing jumps. The set-point is sent again
        (a move shorter than the tolerance); a send time later than the clock's now (another
        clock's) counts as now. Returns whether the state was put back."""
        with self._lock:
            self.arm.require(LifecycleState.ACTIVE, action="restore the motion state")
            setpoint = np.array(motion.setpoint, dtype=float)
            if setpoint.shape != (len(self.limits),) or not np.all(np.isfinite(setpoint)):
                return False
            low, high = self._bounds()
            if np.any(setpoint < low) or np.any(setpoint > high):
                return False
            measured = self.arm.read().positions
            if not np.all(np.abs(measured - setpoint) <= self.safety.arrival_tolerance):
                return False
            self.arm.command(setpoint)
            self._setpoint = setpoint
            self._last_sent_time = min(float(motion.sent_at), self.arm.clock.now())
            return True

    def negotiated(self) -> dict[str, str]:
        return self.arm.negotiated()

    def homing(self) -> Homeable | None:
        """The backend's homing, for the wizard's zero step; None when it has none (a
        simulated arm's zero is where the model says)."""
        return self.arm if isinstance(self.arm, Homeable) else None

    def line_counters(self) -> dict[str, dict[str, int]]:
        """What went wrong on the backend's lines, and was retried or survived, by line
        (the Dynamixel bus, the CAN bus): counters since the backend was opened. A backend
        without a line (the simulator) has none."""
        counters = getattr(self.arm, "line_counters", None)
        return counters() if callable(counters) else {}

    def close(self) -> None:
        self._watchdog_stop.set()
        with self._lock:
            self.arm.close()

    def read(self) -> JointState:
        with self._lock:
            return self._observed(self.arm.read())

    def enable(self) -> None:
        with self._lock:
            self.arm.enable()

    def disable(self) -> None:
        with self._lock:
            self._watchdog_armed = False
            self.arm.disable()

    def check_held(self, state: JointState | None = None) -> dict[str, float]:
        try:
            return self.arm.check_held(self.safety.hold_tolerance, state)
        except HeldJointError:
            self.estop()
            raise

    # --- safety ---------------------------------------------------------------------
    def estop(self) -> None:
        """Stop now and latch; nothing moves until `reset_estop()` and `activate()`."""
        with self._lock:
            self._estop_latched = True
            self._watchdog_armed = False
            self.arm.estop()

    def reset_estop(self) -> None:
        """Clear the latch; the arm is left inactive and must be activated again."""
        with self._lock:
            self._estop_latched = False
            if self.arm.state is LifecycleState.ACTIVE:
                self.arm.deactivate()

    def limit(self, positions: np.ndarray) -> CommandResult:
        """What `command(positions)` would send now, without sending it."""
        requested = np.asarray(positions, dtype=float)
        if requested.shape != (len(self.limits),):
            raise UnsafeCommandError(
                self.device_name,
                f"command needs {len(self.limits)} positions, got shape {requested.shape}",
            )
        # Array methods, not np.all/np.clip: this runs twice a control cycle, and numpy's
        # module-level wrappers cost more than the arithmetic on a handful of joints.
        if not np.isfinite(requested).all():
            raise UnsafeCommandError(
                self.device_name, f"non-finite command refused, nothing sent: {requested}"
            )
        reasons: list[str] = []
        target = self._clip_to_limits(requested, reasons)
        sent = self._rate_limited(target, reasons)
        clipped = bool((sent != requested).any())
        return CommandResult(requested, sent, clipped, tuple(reasons))

    def command(self, positions: np.ndarray) -> CommandResult:
        """Send one rate-limited, clipped set-point; returns what was really sent."""
        with self._lock:
            self._check_can_move()
            result = self.limit(positions)
            self._send(result.sent)
            self._watchdog_armed = True
            return self._observed(result)

    def move_to(
        self,
        positions: np.ndarray,
        timeout: float | None = None,
        tolerance: float | None = None,
    ) -> MoveResult:
        """Ramp to `positions` at the rate limit and wait until the arm arrives."""
        timeout = self.safety.move_timeout if timeout is None else timeout
        tolerance = self.safety.arrival_tolerance if tolerance is None else tolerance
        clock = self.arm.clock
        with self._lock:
            self._check_can_move()
            probe = self.limit(positions)
            reasons: list[str] = []
            goal = self._clip_to_limits(probe.requested, reasons)
            goal.setflags(write=False)  # every step's CommandResult shares it (`hal.types.frozen`)
            target = CommandResult(probe.requested, goal, bool(reasons), tuple(reasons))
            deadline = clock.now() + timeout
            period = self.safety.control_period
            goal_list = goal.tolist()
            while True:
                self._check_can_move()
                # `limit(goal)` without its checks of the goal, which passed above (the goal is
                # finite, of the arm's size and inside the limits): only the rate limit acts.
                step_reasons: list[str] = []
                sent_list = goal_list if self._setpoint is None else self._stepped(goal_list, step_reasons)
                sent = frozen(sent_list)
                step = CommandResult(goal, sent, sent_list != goal_list, tuple(step_reasons))
                self._send(sent)
                self._observed(step)
                clock.sleep(period)
                state = self._observed(self.arm.read())
                self.check_held(state)
                if (sent_list == goal_list
                        and all(abs(q - g) <= tolerance for q, g in zip(state.positions.tolist(), goal_list))):
                    self._watchdog_armed = False
                    return MoveResult(state, target)
                if clock.now() > deadline:
                    self._watchdog_armed = False
                    self.arm.estop()
                    raise MoveTimeoutError(
                        self.device_name,
                        f"did not arrive within {timeout:.2f} s: at "
                        f"{np.round(np.degrees(state.positions), 2).tolist()} deg, target "
                        f"{np.round(np.degrees(goal), 2).tolist()} deg, tolerance "
                        f"{math.degrees(tolerance):.2f} deg",
                    )

    def poll_watchdog(self) -> bool:
        """Stop the arm if a motion stalled past the timeout; returns True when it tripped."""
        with self._lock:
            if not self._watchdog_armed or self.arm.state is not LifecycleState.ACTIVE:
                return False
            stalled = self.arm.clock.now() - self._last_sent_time
            if stalled <= self.safety.watchdog_timeout:
                return False
            self._watchdog_armed = False
            self._watchdog_reason = (
                f"control loop silent for {stalled:.3f} s in mid-motion "
                f"(watchdog {self.safety.watchdog_timeout:.3f} s); arm stopped"
            )
            self.trips += 1
            self.arm.estop()
            self.arm.deactivate()
            return True

    # --- internals ------------------------------------------------------------------
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self._low, self._high

    def _seed(self) -> None:
        self._setpoint = np.clip(self.arm.read().positions, *self._bounds())
        self._last_sent_time = self.arm.clock.now()
        self._watchdog_reason = None
        self._watchdog_armed = False

    def _refuse_outside_limits(self, measured: np.ndarray) -> None:
        # Holding the measured position is the only jump-free start, and it must be legal.
        slack = self.safety.arrival_tolerance
        for name, lim, value in zip(self.joint_names, self.limits, measured):
            if not lim.contains(float(value), slack):
                raise UnsafeCommandError(
                    self.device_name,
                    f"{name} measured at {math.degrees(value):.2f} deg, outside the calibrated limits "
                    f"[{math.degrees(lim.lower):.2f}, {math.degrees(lim.upper):.2f}] deg; move it inside "
                    "with torque off, or recalibrate, before activating",
                )

    def _check_can_move(self) -> None:
        if self._estop_latched:
            raise EStopLatchedError(self.device_name, "e-stop latched; reset_estop() then activate()")
        self.poll_watchdog()
        if self._watchdog_reason is not None and self.arm.state is not LifecycleState.ACTIVE:
            raise WatchdogError(self.device_name, self._watchdog_reason + "; activate() to resume")
        self.arm.require(LifecycleState.ACTIVE, action="command")

    def _clip_to_limits(self, requested: np.ndarray, reasons: list[str]) -> np.ndarray:
        target = requested.copy()
        if (requested >= self._low).all() and (requested <= self._high).all():
            return target  # the usual case, checked at once
        for i, (name, lim) in enumerate(zip(self.joint_names, self.limits)):
            if requested[i] < lim.lower or requested[i] > lim.upper:
                side, bound = ("below", lim.lower) if requested[i] < lim.lower else ("above", lim.upper)
                reasons.append(
                    f"{name} {math.degrees(requested[i]):.2f} deg {side} limit "
                    f"{math.degrees(bound):.2f} deg"
                )
                target[i] = lim.clip(requested[i])
        return target

    def _rate_limited(self, target: np.ndarray, reasons: list[str]) -> np.ndarray:
        if self._setpoint is None:
            return target
        return frozen(self._stepped(target.tolist(), reasons))

    def _stepped(self, target: list[float], reasons: list[str]) -> list[float]:
        """The set-point one rate-limited step from the last one towards `target` (rad, one per
        joint, finite), clipped to the limits; what limited it appended to `reasons`."""
        assert self._setpoint is not None
        elapsed = max(0.0, self.arm.clock.now() - self._last_sent_time)
        max_step = self.safety.max_speed * min(elapsed, self.safety.control_period)
        # Per joint in Python floats: the very IEEE operations numpy's minimum, maximum and
        # subtraction make (all finite here), without their per-call cost on a handful of
        # joints, twice a control cycle.
        sent = []
        for i, (goal, at, low, high) in enumerate(zip(target, self._setpoint.tolist(), self._low_list,
                                                      self._high_list)):
            step = goal - at
            if abs(step) > max_step:
                reasons.append(f"{self.joint_names[i]} rate-limited to {math.degrees(self.safety.max_speed):.1f} deg/s")
            # Clipping after the step keeps a set-point that started outside new limits moving in.
            sent.append(min(max(at + min(max(step, -max_step), max_step), low), high))
        return sent

    def _observed(self, item: _Seen) -> _Seen:
        if self.observer is not None:
            self.observer(item)
        return item

    def _send(self, sent: np.ndarray) -> None:
        self.arm.command(sent)
        self._setpoint = frozen(sent)  # a copy unless read-only already: it is never written in place
        self._last_sent_time = self.arm.clock.now()

    def _watch(self) -> None:
        period = min(self.safety.control_period, self.safety.watchdog_timeout / 4)
        while not self._watchdog_stop.wait(period):
            try:
                self.poll_watchdog()
            except Exception:  # noqa: BLE001 - a failing device must not kill the watchdog
                continue
