"""The overhead camera: framing, projection against the rendered image, colours."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hal.geometry import forward
from pointing.setup.config import VisionConfig, load
from sim_backend.world import SimWorld
from tests.sim_backend.blobs import centroid, hsv, mask


@pytest.fixture(scope="module")
def vision() -> VisionConfig:
    return load(None).vision


def grid_points(world: SimWorld, n: int = 41) -> np.ndarray:
    j1, j2 = world.spec.arm.limits
    q = np.stack(np.meshgrid(np.linspace(j1.lower, j1.upper, n),
                             np.linspace(j2.lower, j2.upper, n)), axis=-1).reshape(-1, 2)
    return forward(world.spec.arm, q)


def pointing_targets(world: SimWorld) -> np.ndarray:
    criterion, j1 = world.spec.pointing, world.spec.arm.limits[0]
    targets = []
    for angle in np.linspace(j1.lower, j1.upper, 41):
        hand = forward(world.spec.arm, np.array([angle, world.spec.arm.limits[1].upper]))
        unit = (hand - criterion.eye) / np.linalg.norm(hand - criterion.eye)
        targets += [hand + d * unit for d in world.options.out_of_reach_m]
    return np.array(targets)


def test_image_is_bgr_of_the_camera_size(world: SimWorld) -> None:
    image = world.render()
    assert image.shape == (world.spec.camera.height, world.spec.camera.width, 3)
    assert image.dtype == np.uint8 and image.flags.c_contiguous


@pytest.mark.parametrize("which", ["world", "other_world"])
def test_view_holds_reach_shoulder_and_pointing_targets(which: str, request: pytest.FixtureRequest) -> None:
    world: SimWorld = request.getfixturevalue(which)
    opts = world.options
    assert world.in_view(grid_points(world), world.fingertip_height, opts.fingertip_radius_m)
    assert world.in_view(np.zeros(2))
    assert world.in_view(pointing_targets(world), world.object_height, opts.object_radius_m)
    ratio = world.view.width / world.view.height
    assert ratio == pytest.approx(world.spec.camera.width / world.spec.camera.height)


def test_default_scale_is_about_ten_pixels_per_centimetre(world: SimWorld) -> None:
    along_x = np.linalg.norm(world.project(np.array([0.1, 0.0])) - world.project(np.array([0.0, 0.0])))
    along_y = np.linalg.norm(world.project(np.array([0.0, 0.1])) - world.project(np.array([0.0, 0.0])))
    assert along_x == pytest.approx(along_y, rel=1e-6)
    assert 8.5 < along_x / 10 < 11.5


def test_image_axes_follow_the_table(world: SimWorld) -> None:
    u0, v0 = world.project(np.zeros(2))
    u1, _ = world.project(np.array([0.1, 0.0]))
    _, v1 = world.project(np.array([0.0, 0.1]))
    assert u1 > u0 and v1 < v0  # +x to the right, +y (away from the backplane) upwards


@pytest.mark.parametrize("xy", [(0.12, 0.22), (0.30, 0.05), (0.05, 0.33), (0.25, 0.30), (-0.12, 0.30)])
def test_object_centroid_is_where_project_says(world: SimWorld, vision: VisionConfig, xy: tuple) -> None:
    world.arm.reset(np.radians([40.0, 60.0]))  # folded out of the way of every placement
    world.place_object(np.array(xy))
    found = centroid(world.render(), vision.object)
    assert found is not None
    expected = world.project(world.object_xy(), world.object_height)
    assert np.linalg.norm(found - expected) < 1.0
    world.arm.reset(np.array(world.spec.rest_pose))


def test_fingertip_centroid_is_where_project_says(world: SimWorld, vision: VisionConfig) -> None:
    world.remove_object()
    rng = np.random.default_rng(3)
    j1, j2 = world.spec.arm.limits
    errors = []
    for q in rng.uniform([j1.lower, j2.lower], [j1.upper, j2.upper], (8, 2)):
        world.arm.reset(q)
        found = centroid(world.render(), vision.hand)
        assert found is not None
        errors.append(np.linalg.norm(found - world.project(world.fingertip_xy(), world.fingertip_height)))
    assert max(errors) < 1.0
    world.arm.reset(np.array(world.spec.rest_pose))


def test_balls_keep_clean_hues_and_the_table_is_white(world: SimWorld, vision: VisionConfig) -> None:
    world.place_object(np.array([0.2, 0.25]))
    image = world.render()
    colours = hsv(image)
    pink = colours[mask(image, vision.object)]
    orange = colours[mask(image, vision.hand)]
    assert np.median(pink[:, 0]) == pytest.approx(330, abs=5) and pink[:, 1].min() > 0.55
    assert np.median(orange[:, 0]) == pytest.approx(30, abs=5) and orange[:, 1].min() > 0.9
    # Whole balls pass the default thresholds: area close to pi r^2 in pixels.
    r_px = world.options.object_radius_m * world.view.pixels_per_metre(world.object_height * 2)
    assert len(pink) == pytest.approx(math.pi * r_px**2, rel=0.1)
    u, v = np.round(world.project(np.array([0.25, 0.12]))).astype(int)
    assert image[v, u].tolist() == [255, 255, 255]


def test_backplane_stays_out_of_the_fingertips_way(world: SimWorld) -> None:
    nearest = grid_points(world, 81)[:, 1].min() - world.options.fingertip_radius_m
    assert world.backplane_front_y < min(nearest, 0.0)


def test_removed_object_is_gone(world: SimWorld, vision: VisionConfig) -> None:
    world.place_object(np.array([0.2, 0.2]))
    assert world.object_xy() is not None
    world.remove_object()
    assert world.object_xy() is None
    assert centroid(world.render(), vision.object) is None
