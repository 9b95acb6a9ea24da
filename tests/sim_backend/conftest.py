"""Worlds and robots built from the product's own config, shared per module to stay fast."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from hal.registry import Robot, RobotSpec
from pointing.setup.config import load, robot_spec
from sim_backend.backend import open_robot
from sim_backend.options import Options
from sim_backend.world import SimWorld

# A different arm, given only through the config: longer links, another J1 range, and
# held joints away from zero (which must not move the fingertip).
OTHER_ARM: dict[str, Any] = {
    "arm": {
        "link_lengths_m": [0.18, 0.22],
        "limits_deg": {"j1": [20.0, 120.0], "j2": [60.0, 180.0]},
        "held_deg": {"j3": 0.0, "j4": 30.0, "j5": -20.0, "j6": 10.0},
    },
    "seed": 11,
}


def build(overrides: dict[str, Any] | None = None) -> tuple[RobotSpec, Options]:
    """The spec and options exactly as the product builds them."""
    cfg = load(None, overrides)
    return robot_spec(cfg), cfg.backend_options


@pytest.fixture(scope="module")
def spec_options() -> tuple[RobotSpec, Options]:
    return build()


@pytest.fixture(scope="module")
def world(spec_options: tuple[RobotSpec, Options]) -> Iterator[SimWorld]:
    with SimWorld(*spec_options) as w:
        yield w


@pytest.fixture(scope="module")
def other_world() -> Iterator[SimWorld]:
    with SimWorld(*build(OTHER_ARM)) as w:
        yield w


@pytest.fixture(scope="module")
def robot(spec_options: tuple[RobotSpec, Options]) -> Iterator[Robot]:
    """An opened sim robot with arm and camera active."""
    with open_robot(*spec_options) as r:
        for device in (r.arm, r.camera):
            device.configure()
            device.activate()
        yield r
