"""The simulated arm behind the HAL's Arm template: position motors in simulated time."""

from __future__ import annotations

import numpy as np

from hal.arm import Arm
from hal.errors import DeviceFault
from sim_backend.clock import SimClock
from sim_backend.world import SimWorld


class SimArm(Arm):
    """The world's arm body seen through hal.arm.Arm.

    It starts where the world built it (the rest pose, held joints at their hold positions);
    from then on only its motors move it, as simulated time passes on `clock`.
    """

    def __init__(self, world: SimWorld, clock: SimClock, name: str = "sim-arm") -> None:
        super().__init__(world.spec.arm, clock, name)
        self.body = world.arm
        self.faults = world.faults

    def _read_positions(self) -> tuple[np.ndarray, dict[str, float]]:
        self._answering()
        return self.body.read()

    def _write_positions(self, positions: np.ndarray) -> None:
        self._answering()
        self._refuse_outside_limits(positions)
        self.body.drive(positions)

    def _stop(self) -> None:
        if self.faults.arm_failed:
            return  # a silent arm takes no stop; its motors hold the last set-point
        # Hold where the arm is now: with the motor gains it stops within a physics step or two.
        positions, _ = self.body.read()
        self.body.drive(positions)

    def _answering(self) -> None:
        if self.faults.arm_failed:
            raise DeviceFault(self.device_name, f"arm stopped answering at tick {self.faults.arm_at} "
                                                "(fault injected by [sim] fail_arm_at_tick)")
