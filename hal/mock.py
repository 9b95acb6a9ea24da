"""A mock arm that is a product, not a test trick: a first-order motion model with knobs.

It runs the learner without a simulator or hardware, and its failure knobs (a stuck joint,
a held joint that drifts, a drive fault) let every safety path be exercised. Every
set-point it receives is kept in `received`, which is how tests prove what reached it; like
every backend it refuses a target outside the limits instead of clipping it.
"""

from __future__ import annotations

import numpy as np

from hal.arm import Arm
from hal.clock import ManualClock
from hal.errors import DeviceFault
from hal.spec import ArmSpec


class MockArm(Arm):
    def __init__(
        self,
        spec: ArmSpec,
        clock: ManualClock | None = None,
        start: np.ndarray | None = None,
        speed: float = np.radians(180.0),
        name: str = "mock-arm",
    ) -> None:
        self.manual_clock = clock or ManualClock()
        super().__init__(spec, self.manual_clock, name)
        lower = np.array([lim.lower for lim in spec.limits])
        upper = np.array([lim.upper for lim in spec.limits])
        self.position = np.array(start, dtype=float) if start is not None else (lower + upper) / 2
        self.target = self.position.copy()
        self.held_position = dict(spec.held)
        self.speed = speed
        self.received: list[np.ndarray] = []
        self.received_times: list[float] = []
        self.stops = 0
        # failure knobs
        self.stuck: set[int] = set()
        self.fault: str | None = None
        self.manual_clock.on_sleep.append(self._advance)

    def _advance(self, seconds: float) -> None:
        step = self.speed * seconds
        for i in range(len(self.position)):
            if i not in self.stuck:
                self.position[i] += np.clip(self.target[i] - self.position[i], -step, step)

    def drift_held(self, name: str, offset: float) -> None:
        self.held_position[name] = self.spec.held[name] + offset

    def _check_fault(self) -> None:
        if self.fault is not None:
            raise DeviceFault(self.device_name, self.fault)

    def _read_positions(self) -> tuple[np.ndarray, dict[str, float]]:
        self._check_fault()
        return self.position.copy(), dict(self.held_position)

    def _write_positions(self, positions: np.ndarray) -> None:
        self._check_fault()
        self._refuse_outside_limits(positions)
        self.received.append(np.array(positions, dtype=float))
        self.received_times.append(self.manual_clock.now())
        self.target = np.array(positions, dtype=float)

    def _stop(self) -> None:
        self.stops += 1
        self.target = self.position.copy()
