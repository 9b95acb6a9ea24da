"""The robots the simulated backends open: a `Robot` with the handles tests, drills and the
wizard's `--auto` look into, as typed fields instead of a dictionary of anything."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

from hal.registry import Robot
from sim_backend.world import SimWorld

__all__ = ["EmulatedRobot", "SimRobot"]

EmulatorT = TypeVar("EmulatorT")
LabArmT = TypeVar("LabArmT")
BridgeT = TypeVar("BridgeT")


@dataclass(kw_only=True)
class SimRobot(Robot):
    """A robot in the PyBullet world: `world` is the world itself (also its ground truth);
    `powered()` says whether the arm's power stage is on as the device itself reports it (the
    simulated arm's enable, the emulated servos' torque, the emulated drives' state), which
    the contract suite checks after a failed transition."""

    world: SimWorld
    powered: Callable[[], bool]


@dataclass(kw_only=True)
class EmulatedRobot(SimRobot, Generic[EmulatorT, LabArmT, BridgeT]):
    """The lab's arm code over emulated firmware whose servos or drives are the world's arm:
    the emulator, the lab's arm (behind `arm`'s safety layer) and the bridge between them."""

    emulator: EmulatorT
    lab_arm: LabArmT
    bridge: BridgeT
