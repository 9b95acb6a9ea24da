"""Profile position motion: a velocity- and acceleration-limited move to a target."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class ProfileMotion:
    """Position demand of a drive in counts, integrated in small time steps.

    Speed toward the target is the lower of the profile velocity and the speed from which the
    deceleration can still stop at the target; velocity changes are limited by the
    acceleration (speeding up) and deceleration (slowing down). The braking curve is the
    discrete one (speed k * decel * dt covers decel * dt^2 * k (k + 1) / 2 while braking), so
    the last steps land on the target with no jump in speed beyond about two decel * dt.
    """

    position: float = 0.0
    velocity: float = 0.0

    def step(self, dt: float, target: float | None, v_max: float, accel: float,
             decel: float) -> None:
        """Advance by ``dt`` seconds; ``target=None`` brakes to a standstill (quick stop, halt)."""
        if dt <= 0:
            return
        v_max, accel, decel = max(v_max, 1.0), max(accel, 1.0), max(decel, 1.0)
        if target is None:
            desired = 0.0
        else:
            distance = target - self.position
            step = decel * dt
            k = math.sqrt(0.25 + 2.0 * abs(distance) / (step * dt)) - 0.5
            desired = math.copysign(min(v_max, k * step), distance)
        speeding_up = abs(desired) > abs(self.velocity) and desired * self.velocity >= 0
        limit = (accel if speeding_up else decel) * dt
        self.velocity += max(-limit, min(limit, desired - self.velocity))
        new_position = self.position + self.velocity * dt
        crossing = target is not None and (target - self.position) * (target - new_position) <= 0
        # Crossing or touching the target this step at a speed the ramp can end from: arrive
        # instead of overshooting, the discrete counterpart of ending the deceleration there.
        if crossing and target is not None and abs(self.velocity) <= decel * dt * (1.0 + 1e-9):
            self.position, self.velocity = float(target), 0.0
            return
        self.position = new_position

    def stop_here(self) -> None:
        self.velocity = 0.0

    @property
    def standing(self) -> bool:
        return self.velocity == 0.0
