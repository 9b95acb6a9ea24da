"""The scripted demonstrator: where it puts the object, and when it hands it over."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hal.demonstrator import Placement
from hal.geometry import forward, reachable
from hal.registry import Robot
from sim_backend.demonstrator import ScriptedDemonstrator
from sim_backend.world import SimWorld
from tests.sim_backend.conftest import build


def placements(world: SimWorld, seed: int, kinds: list[Placement]) -> list[np.ndarray | None]:
    spec, options = build({"seed": seed})
    demo = ScriptedDemonstrator(spec, world, options)
    out = []
    for kind in kinds:
        demo.place(kind)
        out.append(world.object_xy())
    return out


@pytest.mark.parametrize("which", ["world", "other_world"])
def test_in_reach_is_reachable_in_view_and_off_the_rest_area(
        which: str, request: pytest.FixtureRequest) -> None:
    world: SimWorld = request.getfixturevalue(which)
    demo = ScriptedDemonstrator(world.spec, world, world.options)
    rest = forward(world.spec.arm, np.array(world.spec.rest_pose))
    for _ in range(100):
        demo.place(Placement.IN_REACH)
        xy = world.object_xy()
        assert xy is not None and reachable(world.spec.arm, xy)
        assert world.in_view(xy, world.object_height, world.options.object_radius_m)
        assert np.linalg.norm(xy - rest) >= 2 * world.options.object_radius_m
        np.testing.assert_allclose(xy, demo.last_target, atol=1e-9)


@pytest.mark.parametrize("which", ["world", "other_world"])
def test_out_of_reach_is_unreachable_in_view_and_pointable(
        which: str, request: pytest.FixtureRequest) -> None:
    world: SimWorld = request.getfixturevalue(which)
    spec = world.spec
    demo = ScriptedDemonstrator(spec, world, world.options)
    near, far = world.options.out_of_reach_m
    for _ in range(100):
        demo.place(Placement.OUT_OF_REACH)
        xy = world.object_xy()
        assert xy is not None and not reachable(spec.arm, xy)
        assert world.in_view(xy, world.object_height, world.options.object_radius_m)
        pose = spec.pointing.pointing_pose(xy)
        assert pose is not None and spec.pointing.points_at(pose, xy)
        np.testing.assert_allclose(pose, demo.last_pose, atol=1e-6)
        beyond = np.linalg.norm(xy - forward(spec.arm, pose))
        assert near - 1e-9 <= beyond <= far + 1e-9


def test_out_of_reach_targets_spread_over_the_pointing_range(world: SimWorld) -> None:
    demo = ScriptedDemonstrator(world.spec, world, world.options)
    angles = []
    for _ in range(200):
        demo.place(Placement.OUT_OF_REACH)
        angles.append(demo.last_pose[0])
    j1 = world.spec.arm.limits[0]
    assert min(angles) < j1.lower + 0.1 * j1.span and max(angles) > j1.upper - 0.1 * j1.span


def test_none_takes_the_object_away(world: SimWorld) -> None:
    demo = ScriptedDemonstrator(world.spec, world, world.options)
    demo.place(Placement.IN_REACH)
    demo.place(Placement.NONE)
    assert world.object_xy() is None and demo.last_target is None


def test_same_seed_same_placements(world: SimWorld) -> None:
    kinds = [Placement.IN_REACH, Placement.OUT_OF_REACH, Placement.NONE] * 4
    first, again, other = (placements(world, s, kinds) for s in (5, 5, 6))
    for a, b in zip(first, again):
        assert (a is None and b is None) or np.array_equal(a, b)
    assert any(a is not None and not np.array_equal(a, c) for a, c in zip(first, other))


def test_watch_hands_the_object_over_only_when_pointing(robot: Robot) -> None:
    world, demo = robot.truth, robot.demonstrator
    spec, criterion = world.spec.arm, world.spec.pointing
    demo.place(Placement.OUT_OF_REACH)
    target = world.object_xy().copy()
    pose = demo.last_pose

    # Pointing, but off by more than the angle tolerance: nothing happens.
    off = pose + np.array([math.radians(8.0), 0.0])
    if not spec.limits[0].contains(off[0]):
        off = pose - np.array([math.radians(8.0), 0.0])
    robot.arm.move_to(off)
    assert criterion.angle_error(robot.arm.read().positions, target) > criterion.angle_tolerance
    assert demo.watch(robot.arm.read()) is False
    np.testing.assert_array_equal(world.object_xy(), target)

    # A bent arm aimed at it is not pointing either.
    robot.arm.move_to(pose - np.array([0.0, math.radians(30.0)]))
    assert demo.watch(robot.arm.read()) is False

    robot.arm.move_to(pose)
    state = robot.arm.read()
    assert criterion.points_at(state.positions, target)
    assert demo.watch(state) is True
    tip = world.fingertip_xy()
    handed = world.object_xy()
    np.testing.assert_allclose(demo.last_push, handed)
    # beside the hand, not under it: in reach, clear of the fingertip ball, in view
    gap = np.linalg.norm(handed - tip)
    assert gap == pytest.approx(robot_options().fingertip_radius_m + 2 * robot_options().object_radius_m, abs=1e-6)
    assert reachable(spec, handed)
    assert np.linalg.norm(handed - target) > 0.02

    # Now it is beside the hand, in reach: no more pointing there.
    assert demo.watch(robot.arm.read()) is False


def test_watch_without_object_is_false(robot: Robot) -> None:
    robot.demonstrator.place(Placement.NONE)
    assert robot.demonstrator.watch(robot.arm.read()) is False


def robot_options():
    from pointing.setup.config import load

    return load(None).backend_options


@pytest.mark.parametrize("tolerance", [1.0, None])  # None: the default, 1.5 deg (departure 7)
def test_a_stricter_demonstrator_waits_for_a_clearer_gesture(world: SimWorld, tolerance: float | None) -> None:
    """`[sim] reaction_tolerance_deg`: the person reacts to a gesture that plainly points,
    while the success metric keeps `pointing.angle_tolerance_deg`."""
    spec, options = build({"seed": 4})
    if tolerance is not None:
        options = options.model_copy(update={"reaction_tolerance_deg": tolerance})
    strict = ScriptedDemonstrator(spec, world, options)
    criterion = spec.pointing
    strict.place(Placement.OUT_OF_REACH)
    target, pose = world.object_xy().copy(), strict.last_pose
    # Turn the shoulder until the gesture is 2 deg off at the eye: pointing by the metric.
    step = math.radians(0.05)
    off = pose.copy()
    while criterion.angle_error(off, target) < math.radians(2.0):
        off = off + np.array([step, 0.0])
    assert criterion.points_at(off, target)

    class Seen:
        def __init__(self, q: np.ndarray) -> None:
            self.positions = q

    assert strict.watch(Seen(off)) is False
    np.testing.assert_array_equal(world.object_xy(), target)
    assert strict.watch(Seen(pose)) is True


def test_a_placement_is_made_again_where_its_note_says_drawing_nothing(world: SimWorld) -> None:
    before = ScriptedDemonstrator(world.spec, world, world.options)
    before.place(Placement.OUT_OF_REACH)
    note, where = before.note(), world.object_xy()
    assert note["xy"] == where.tolist() and note["pose"] is not None
    after = ScriptedDemonstrator(world.spec, world, world.options)  # a new process's, as on a resume
    after.place(Placement.IN_REACH)  # the object is somewhere else now
    drawn = after.rng.bit_generator.state
    after.place_again(Placement.OUT_OF_REACH, handed_over=False, note=note, seen_px=[1.0, 2.0])
    np.testing.assert_array_equal(world.object_xy(), where)
    assert after.rng.bit_generator.state == drawn
    assert after.last_placement is Placement.OUT_OF_REACH
    np.testing.assert_array_equal(after.last_target, before.last_target)
    np.testing.assert_array_equal(after.last_pose, before.last_pose)
    after.place_again(Placement.OUT_OF_REACH, handed_over=True, note={**note, "xy": [0.05, 0.2]})
    np.testing.assert_array_equal(world.object_xy(), [0.05, 0.2])
    np.testing.assert_array_equal(after.last_push, [0.05, 0.2])


def test_without_a_note_a_new_placement_of_the_kind_is_made(world: SimWorld) -> None:
    demo = ScriptedDemonstrator(world.spec, world, world.options)
    world.remove_object()
    demo.place_again(Placement.IN_REACH, handed_over=False, note=None)
    xy = world.object_xy()
    assert xy is not None and reachable(world.spec.arm, xy) and demo.last_placement is Placement.IN_REACH
    demo.place_again(Placement.OUT_OF_REACH, handed_over=True, note=None)
    hand = forward(world.spec.arm, world.arm.read()[0])
    gap = world.options.fingertip_radius_m + 2 * world.options.object_radius_m
    assert math.isclose(float(np.linalg.norm(world.object_xy() - hand)), gap, rel_tol=1e-6)
