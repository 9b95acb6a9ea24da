"""The scripted demonstrator: places the object as each LCAS stage asks, and reacts to pointing."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from hal.demonstrator import Demonstrator, Placement, Spot
from hal.geometry import area_uniform_joints, beyond_hand, clearance, forward, reachable, straight_pose
from hal.registry import RobotSpec
from hal.types import JointState
from sim_backend.options import Options
from sim_backend.world import SimWorld

# Its own stream of the run's seed, so the learner seeded with the same number does not
# draw the very same numbers as the demonstrator.
STREAM = 0x5D3A
GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


class PlacementError(RuntimeError):
    """No placement of the asked kind exists for this arm and camera (config problem)."""


class ScriptedDemonstrator(Demonstrator):
    """Puts the object at random places drawn from its own seeded generator.

    IN_REACH: uniform over the area the arm reaches with its joints a few degrees inside
    the limits. OUT_OF_REACH: past the hand of a random straight-arm pose, on the line from
    the eye, so a pointing pose exists by construction. Both stay wholly in view.
    """

    reach_margin = math.radians(3.0)  # in-reach objects are never at the very limits
    pointing_margin = math.radians(2.0)  # pointing poses keep this far inside J1's limits
    max_tries = 10_000
    clearance = 0.012  # m between the object and the arm, perspective included

    def __init__(self, spec: RobotSpec, world: SimWorld, options: Options) -> None:
        self.spec = spec
        self.world = world
        self.options = options
        self.rng = np.random.default_rng([spec.seed, STREAM])
        tolerance = options.reaction_tolerance_deg
        self.reaction = spec.pointing if tolerance is None else dataclasses.replace(
            spec.pointing, angle_tolerance=math.radians(tolerance))
        self.last_placement: Placement | None = None
        self.last_target: np.ndarray | None = None  # where the object was put last
        self.last_pose: np.ndarray | None = None  # the pointing pose an out-of-reach one is for
        self.last_push: np.ndarray | None = None  # where watch() last moved the object to
        self.pushes = 0
        # A teacher varies where the far object goes: successive out-of-reach placements
        # walk J1's range by the golden ratio from a random start (well spread, never a grid).
        self.spread_phase = float(self.rng.uniform())
        self.far_placements = 0

    # --- Demonstrator ----------------------------------------------------------------
    def place(self, placement: Placement) -> None:
        placement = Placement(placement)
        self.last_pose = None
        if placement is Placement.NONE:
            self.world.remove_object()
            target = None
        elif placement is Placement.IN_REACH:
            target = self.sample_in_reach()
        else:
            target, self.last_pose = self.sample_out_of_reach()
        if target is not None:
            self.world.place_object(target)
        self.last_placement, self.last_target = placement, target

    def watch(self, state: JointState) -> bool:
        obj = self.world.object_xy()
        if obj is None or not self.reaction.points_at(state.positions, obj):
            return False
        # A person hands the object over: beside the hand, within reach and in plain view,
        # so the robot must find it again by vision and capture it.
        SimStagehand(self).hand_over(state.positions)
        return True

    def place_at(self, spot: Spot) -> None:
        """The object exactly at the spot asked (the camera evaluation's fresh targets)."""
        self.world.place_object(np.asarray(spot.xy, dtype=float))

    def note(self) -> dict[str, Any]:
        """Where the object is now (table metres; None: off the table), and the target and
        pointing pose of the last placement: what `place_again` needs to make it again."""
        return {"xy": _listed(self.world.object_xy()), "target": _listed(self.last_target),
                "pose": _listed(self.last_pose)}

    def place_again(self, placement: Placement, *, handed_over: bool, note: Mapping[str, Any] | None,
                    seen_px: Sequence[float] | None = None) -> None:
        """The object back where `note` says, drawing nothing; without a note (a run that
        did not record one), a new placement of the kind asked, handed over beside the
        hand where the arm stands now if it had been."""
        placement = Placement(placement)
        if note is None:
            self.place(placement)
            if handed_over:
                self.last_push = self.handover_point(self.world.arm.read()[0])
                self.world.place_object(self.last_push)
            return
        xy = _array(note.get("xy"))
        if xy is None:
            self.world.remove_object()
        else:
            self.world.place_object(xy)
        self.last_placement = placement
        self.last_target, self.last_pose = _array(note.get("target")), _array(note.get("pose"))
        if handed_over:
            self.last_push = xy

    def handover_point(self, joints: np.ndarray) -> np.ndarray:
        hand = forward(self.spec.arm, joints)
        gap = self.options.fingertip_radius_m + 2 * self.options.object_radius_m
        inward = -hand / np.linalg.norm(hand)
        side = np.array([-inward[1], inward[0]])
        for _ in range(self.max_tries):
            angle = self.rng.uniform(-math.pi / 2, math.pi / 2)
            xy = hand + gap * (math.cos(angle) * inward + math.sin(angle) * side)
            if reachable(self.spec.arm, xy) and self._in_view(xy) and self._clear_of_arm(xy, joints):
                return xy
        raise PlacementError("no free table point within reach beside the hand to hand the object over")

    # --- snapshots --------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The random generator's state and what was placed last: JSON-able."""
        return {
            "rng": self.rng.bit_generator.state,
            "last_placement": None if self.last_placement is None else self.last_placement.value,
            "last_target": _listed(self.last_target),
            "last_pose": _listed(self.last_pose),
            "last_push": _listed(self.last_push),
            "pushes": self.pushes,
            "spread_phase": self.spread_phase,
            "far_placements": self.far_placements,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]
        placement = state["last_placement"]
        self.last_placement = None if placement is None else Placement(placement)
        self.last_target = _array(state["last_target"])
        self.last_pose = _array(state["last_pose"])
        self.last_push = _array(state["last_push"])
        self.pushes = int(state["pushes"])
        self.spread_phase = float(state["spread_phase"])
        self.far_placements = int(state["far_placements"])

    # --- sampling --------------------------------------------------------------------
    def sample_in_reach(self) -> np.ndarray:
        arm = self.spec.arm
        j1, j2 = arm.limits
        m = min(self.reach_margin, j1.span / 4, j2.span / 4)
        rest_hand = self.world.rest_hand_xy()
        for _ in range(self.max_tries):
            q = area_uniform_joints(arm, self.rng, m)
            if q is None:
                continue
            xy = forward(arm, q)
            if (np.linalg.norm(xy - rest_hand) >= 2 * self.options.object_radius_m
                    and self._in_view(xy)
                    and self._clear_of_arm(xy, self.world.arm.read()[0])):
                return xy
        raise PlacementError(f"no in-reach placement in view after {self.max_tries} tries")

    def sample_out_of_reach(self) -> tuple[np.ndarray, np.ndarray]:
        """An out-of-reach target and the pointing pose it was drawn for."""
        criterion, j1 = self.spec.pointing, self.spec.arm.limits[0]
        near, far = self.options.out_of_reach_m
        m = min(self.pointing_margin, j1.span / 4)
        self.far_placements += 1
        for attempt in range(self.max_tries):
            spread = (self.spread_phase + self.far_placements * GOLDEN) % 1.0
            # jitter of a fraction of the spacing; fall back to uniform if that spot is not free
            u = (spread + self.rng.uniform(-0.05, 0.05)) % 1.0 if attempt < 100 else self.rng.uniform()
            pose = straight_pose(self.spec.arm, j1.lower + m + u * (j1.span - 2 * m))
            xy = beyond_hand(criterion, pose, self.rng.uniform(near, far))
            if (not reachable(self.spec.arm, xy)
                    and criterion.pointing_pose(xy) is not None
                    and criterion.points_at(pose, xy)
                    and self._in_view(xy)):
                return xy, pose
        raise PlacementError(f"no out-of-reach placement in view after {self.max_tries} tries")

    def _clear_of_arm(self, xy: np.ndarray, joints: np.ndarray) -> bool:
        """A person does not put the object under the arm: seen from above it would be hidden."""
        to_hand, to_links = clearance(self.spec.arm, joints, xy)
        o = self.options
        return (to_hand >= o.fingertip_radius_m + o.object_radius_m + self.clearance
                and to_links >= o.object_radius_m + self.clearance)

    def _in_view(self, xy: np.ndarray) -> bool:
        return self.world.in_view(xy, self.world.object_height, self.options.object_radius_m)


class SimStagehand:
    """The scripted demonstrator's hands, lent to the person at the keyboard of a rehearsal:
    what they confirm, the simulator does, drawn from the scripted one's seeded generator."""

    def __init__(self, scripted: ScriptedDemonstrator) -> None:
        self.scripted = scripted

    def place(self, placement: Placement) -> None:
        self.scripted.place(placement)

    def hand_over(self, joints: np.ndarray) -> None:
        self.scripted.last_push = self.scripted.handover_point(np.asarray(joints, dtype=float))
        self.scripted.world.place_object(self.scripted.last_push)
        self.scripted.pushes += 1

    def place_at(self, xy: np.ndarray) -> None:
        self.scripted.world.place_object(np.asarray(xy, dtype=float))

    def place_again(self, placement: Placement, *, handed_over: bool, note: Mapping[str, Any] | None,
                    seen_px: Sequence[float] | None = None) -> None:
        self.scripted.place_again(placement, handed_over=handed_over, note=note, seen_px=seen_px)


def _listed(value: np.ndarray | None) -> list[float] | None:
    return None if value is None else [float(v) for v in value]


def _array(value: list[float] | None) -> np.ndarray | None:
    return None if value is None else np.array(value, dtype=float)
