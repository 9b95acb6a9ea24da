"""The `[sim]` section of pointing.toml: what only the simulated world needs to know."""

from __future__ import annotations

from pydantic import Field, field_validator

from hal.config_schema import Strict, interval


class Options(Strict):
    camera_height_m: float = Field(1.0, gt=0.2, le=10.0, description="overhead camera above the table, m (ours)")
    view_margin_m: float = Field(
        0.04, ge=0.0, le=1.0, description="table shown beyond the reachable sector and pointing targets, m (ours)"
    )
    fingertip_radius_m: float = Field(0.02, gt=0.0, le=0.1, description="orange fingertip ball, m (paper: a ball)")
    object_radius_m: float = Field(0.015, gt=0.0, le=0.1, description="pink object ball, m (paper: a ball)")
    physics_hz: int = Field(240, ge=60, le=2000, description="physics steps per simulated second (ours)")
    motor_force_n_m: float = Field(50.0, gt=0.0, description="position-motor force limit, N m (ours)")
    out_of_reach_m: tuple[float, float] = Field(
        (0.03, 0.09), description="out-of-reach objects lie this far beyond the straight arm's hand, m (ours)"
    )

    reaction_tolerance_deg: float | None = Field(
        None, gt=0.0, le=45.0,
        description="the scripted demonstrator reacts when the angle at the eye is within this; unset = pointing.angle_tolerance_deg (ours)",
    )

    @field_validator("out_of_reach_m")
    @classmethod
    def _band(cls, v: tuple[float, float]) -> tuple[float, float]:
        return interval(v, 0.0, 2.0, "m")
