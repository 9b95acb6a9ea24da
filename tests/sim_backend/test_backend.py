"""The `sim` entry of the backend registry."""

from __future__ import annotations

from hal.lifecycle import LifecycleState
from hal.registry import BACKENDS, open_robot
from hal.safety import SafeArm
from sim_backend import backend
from sim_backend.arm import SimArm
from sim_backend.camera import SimCamera
from sim_backend.demonstrator import ScriptedDemonstrator
from sim_backend.world import SimWorld
from tests.sim_backend.conftest import build


def test_registry_opens_the_sim_robot_unconfigured() -> None:
    spec, options = build()
    robot = open_robot("sim", spec, options)
    try:
        assert robot.name == "sim" and BACKENDS["sim"].section == "sim"
        assert BACKENDS["sim"].options_model is backend.Options
        assert isinstance(robot.arm, SafeArm) and isinstance(robot.arm.arm, SimArm)
        assert isinstance(robot.camera, SimCamera)
        assert isinstance(robot.demonstrator, ScriptedDemonstrator)
        assert isinstance(robot.truth, SimWorld) and robot.world is robot.truth
        assert robot.arm.state is LifecycleState.UNCONFIGURED
        assert robot.camera.state is LifecycleState.UNCONFIGURED
        assert robot.arm.arm.clock is robot.camera.clock
    finally:
        robot.close()
    assert robot.truth.client is None
    robot.close()  # twice is harmless
