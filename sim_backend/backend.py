"""Registry entry of the `sim` backend: a PyBullet world behind the HAL interfaces."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from hal.demonstrator import Demonstrator
from hal.lab.keyboard_demonstrator import KeyboardDemonstrator
from hal.registry import Robot, RobotSpec
from hal.safety import SafeArm
from sim_backend.arm import SimArm
from sim_backend.camera import SimCamera
from sim_backend.clock import SimClock
from sim_backend.demonstrator import ScriptedDemonstrator, SimStagehand
from sim_backend.hands import SimHands
from sim_backend.options import Options
from sim_backend.resume import SimResumable
from sim_backend.robots import SimRobot
from sim_backend.world import SimWorld

__all__ = ["Options", "assemble", "open_robot"]

RobotT = TypeVar("RobotT", bound=SimRobot)


def assemble(
    spec: RobotSpec,
    options: Options,
    world: SimWorld,
    clock: SimClock,
    arm: SafeArm,
    *,
    close: Callable[[], None] | None = None,
    resumable: Callable[[SimWorld, ScriptedDemonstrator], Any] = SimResumable,
    moved_by_hand: Callable[[], None] | None = None,
    powered: Callable[[], bool] | None = None,
    robot: Callable[..., RobotT] = SimRobot,  # type: ignore[assignment]
    **fields: Any,
) -> RobotT:
    """The robot around a world and an arm that lives in it: the sim camera, the scripted
    demonstrator (or, in a rehearsal, the person at the keyboard with the scripted one's hands),
    the world as ground truth, and snapshots. Shared by every sim-world backend: `robot` is
    the class it makes (`SimRobot`, or `EmulatedRobot` with its `fields`)."""
    scripted = ScriptedDemonstrator(spec, world, options)
    demonstrator: Demonstrator = scripted
    if spec.person is not None:
        demonstrator = KeyboardDemonstrator(spec=spec.person, stagehand=SimStagehand(scripted))
    return robot(
        arm=arm,
        camera=SimCamera(world, clock),
        demonstrator=demonstrator,
        truth=world,
        resumable=resumable(world, scripted),
        hands=SimHands(world, moved_by_hand),
        on_close=[close or world.close],
        world=world,
        powered=powered or (lambda: arm.arm.enabled),
        **fields,
    )


def open_robot(spec: RobotSpec, options: Options) -> Robot:
    """A new world with its arm, camera and demonstrator; devices come back unconfigured."""
    world = SimWorld(spec, options)
    try:
        clock = SimClock(world)
        arm = SafeArm(SimArm(world, clock), spec.safety)
        return assemble(spec, options, world, clock, arm)
    except Exception:
        world.close()
        raise
