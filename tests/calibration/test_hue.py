"""Hue calibration on synthetic scenes (casts, noise, blur) and on the sim's frames."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from calibration.hue import (
    candidate_regions,
    check,
    overlap,
    propose,
    propose_pair,
    separate,
    shared_hue_deg,
)
from segmentation.colour import ColourRange, find_regions
from tests.calibration.conftest import (
    KERNEL_PX,
    MIN_AREA_PX,
    ORANGE,
    PINK,
    RED,
    Disc,
    Look,
    range_iou,
    scene,
)

SEG = {"min_area_px": MIN_AREA_PX, "kernel_px": KERNEL_PX}


def looks(max_cast: float = 0.15, max_noise: float = 8.0) -> st.SearchStrategy[Look]:
    """White balance off toward warm or cool (R and B opposite) with a little tint in G,
    brightness, sensor noise and a slight blur (sigma up to 0.8 px)."""
    return st.builds(
        lambda warm, tint, brightness, noise, blur: Look((1 - warm, 1 + tint, 1 + warm), brightness, noise, blur),
        st.floats(-max_cast, max_cast), st.floats(-0.05, 0.05), st.floats(0.65, 1.2),
        st.floats(0.0, max_noise), st.floats(0.0, 0.8),
    )


def assert_segments(image: np.ndarray, proposal, truth: np.ndarray, iou_min: float = 0.9) -> float:
    iou = range_iou(image, proposal.colour, truth)
    assert iou >= iou_min, (proposal.colour, iou)
    assert proposal.n_regions == 1, proposal.check.message
    assert proposal.check.ok
    return iou


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(look=looks(), hand_r=st.integers(12, 30), object_r=st.integers(12, 26), seed=st.integers(0, 2**16))
def test_orange_and_pink_segment_under_casts_noise_and_blur(look: Look, hand_r: int, object_r: int,
                                                            seed: int) -> None:
    hand, obj = Disc((85, 95), hand_r, ORANGE), Disc((230, 140), object_r, PINK)
    image = scene([hand, obj], look, seed)
    h, o = propose_pair(image, hand.centre, obj.centre, **SEG)
    assert_segments(image, h, hand.mask())
    assert_segments(image, o, obj.mask())
    assert overlap(h, o).ok and shared_hue_deg(h.colour, o.colour) == 0.0


@settings(max_examples=15, deadline=None)
@given(look=looks(max_cast=0.1, max_noise=5.0), seed=st.integers(0, 2**16))
def test_a_red_ball_wraps_through_zero(look: Look, seed: int) -> None:
    red, blue = Disc((100, 110), 22, RED), Disc((230, 120), 18, (220.0, 0.8, 0.9))
    image = scene([red, blue], look, seed)
    r, b = propose_pair(image, red.centre, blue.centre, **SEG)
    assert r.colour.wraps, r.colour
    assert_segments(image, r, red.mask())
    assert_segments(image, b, blue.mask())


def test_red_and_pink_are_trimmed_apart() -> None:
    red, pink = Disc((100, 110), 22, RED), Disc((230, 120), 18, PINK)
    image = scene([red, pink], Look((0.95, 1.0, 1.05), 1.0, 3.0, 0.5))
    r, p = (propose(image, d.centre, name=n, hue_margin_deg=20.0, **SEG) for n, d in (("hand", red), ("object", pink)))
    assert not overlap(r, p).ok  # the wide margins overlap...
    r, p = separate(image, r, p, kernel_px=KERNEL_PX)
    assert overlap(r, p).ok and overlap(r, p).shared_px == 0  # ...until trimmed, keeping each ball
    assert_segments(image, r, red.mask())
    assert_segments(image, p, pink.mask())


def test_candidates_are_the_discs_and_seed_a_proposal() -> None:
    hand, obj = Disc((85, 95), 20, ORANGE), Disc((230, 140), 15, PINK)
    image = scene([hand, obj], Look((0.88, 1.0, 1.12), 0.9, 4.0, 0.6), seed=3)
    found = candidate_regions(image)
    assert [r.number for r in found] == [1, 2]
    for region, disc in zip(found, (hand, obj)):  # ranked by area: the larger hand first
        assert np.hypot(region.centre[0] - disc.centre[0], region.centre[1] - disc.centre[1]) < 1.5
        assert region.compactness > 0.8
        assert_segments(image, propose(image, region, **SEG), disc.mask())
    # The warm cast moves both hues toward red.
    assert 15.0 < found[0].hue_deg < 30.0 and 330.0 < found[1].hue_deg < 350.0


def test_check_counts_what_the_run_would_see() -> None:
    """`check` and `find_regions` segment exactly as the run's vision does."""
    from pointing.perception.vision import VisionParams, detect

    image = scene([Disc((85, 95), 20, ORANGE), Disc((230, 140), 15, PINK), Disc((250, 50), 8, PINK)])
    hand, obj = ColourRange((15.0, 45.0), 0.45, 0.35), ColourRange((305.0, 350.0), 0.45, 0.35)
    seen = detect(image, VisionParams(hand, obj, **SEG))
    for colour, largest, count in ((hand, seen.hand, seen.hand_regions), (obj, seen.object, seen.object_regions)):
        found = check(image, colour, **SEG)
        assert len(found.regions) == count and found.regions[0] == largest
        assert found.regions == tuple(find_regions(image, colour, **SEG))
    areas = [b.area_px for b in check(image, obj, **SEG).regions]
    assert areas == sorted(areas, reverse=True) and len(areas) == 2


# --- bad input -------------------------------------------------------------------------------


def test_several_regions_and_none_are_reported() -> None:
    image = scene([Disc((85, 95), 20, ORANGE), Disc((230, 140), 15, PINK), Disc((250, 50), 8, PINK)])
    two = check(image, ColourRange((305.0, 350.0), 0.45, 0.35), **SEG, name="object")
    assert not two.ok
    assert two.message == (
        "object range [305, 350] deg finds 2 regions (at (230, 140) 709 px, (250, 50) 197 px); "
        "it must find exactly one"
    )
    with pytest.raises(ValueError, match="finds 2 regions"):
        two.require_one()
    none = check(image, ColourRange((150.0, 200.0), 0.45, 0.35), **SEG, name="hand")
    assert none.message == "hand range [150, 200] deg finds no region of at least 20 px; it must find exactly one"
    one = check(image, ColourRange((15.0, 45.0), 0.45, 0.35), **SEG, name="hand")
    assert one.ok and one.message == "hand range [15, 45] deg finds one region (at (85, 95) 1257 px)"


def test_a_seed_on_the_grey_table_is_refused_naming_the_ball() -> None:
    image = scene([Disc((85, 95), 20, ORANGE)])
    with pytest.raises(ValueError, match=r"^hand: the seed \(200, 60\) lies on grey"):
        propose(image, (200.0, 60.0), name="hand", **SEG)
    with pytest.raises(ValueError, match="outside the 320x240 frame"):
        propose(image, (400.0, 60.0), name="hand", **SEG)


def test_too_small_a_ball_is_refused_naming_it() -> None:
    image = scene([Disc((85, 95), 4, PINK)])
    with pytest.raises(ValueError, match=r"^object: the region has \d+ pixels, at least 100 are needed"):
        propose(image, (85.0, 95.0), name="object", min_area_px=100, kernel_px=KERNEL_PX)


def test_an_unsaturated_region_mask_is_refused() -> None:
    image = scene([])
    table = np.zeros(image.shape[:2], bool)
    table[20:80, 20:80] = True
    with pytest.raises(ValueError, match=r"^hand: the region has 0 saturated pixels"):
        propose(image, table, name="hand", **SEG)


def test_overlapping_ranges_are_reported() -> None:
    image = scene([Disc((85, 95), 20, ORANGE), Disc((230, 140), 15, PINK)])
    hand = check(image, ColourRange((15.0, 45.0), 0.45, 0.35), **SEG, name="hand")
    wide = check(image, ColourRange((300.0, 40.0), 0.45, 0.35), **SEG, name="object")
    found = overlap(hand, wide)
    assert not found.ok and found.shared_px > 1000
    assert found.message.startswith("hand range [15, 45] deg and object range [300, 40] deg share 25.3 deg of hue")
    assert found.message.endswith("the two balls' ranges must not overlap")


def test_two_balls_of_one_colour_cannot_be_separated() -> None:
    a, b = Disc((85, 95), 20, ORANGE), Disc((230, 140), 15, (32.0, 1.0, 1.0))
    image = scene([a, b], Look(noise=3.0))
    with pytest.raises(ValueError, match="cannot be told apart by hue"):
        propose_pair(image, a.centre, b.centre, **SEG)


# --- the sim's frames ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sim() -> Iterator[object]:
    from hal.registry import open_robot
    from pointing.setup.config import load, robot_spec

    cfg = load(None)
    robot = open_robot("sim", robot_spec(cfg), cfg.backend_options)
    try:
        for device in (robot.arm, robot.camera):
            device.configure()
            device.activate()
        yield robot, cfg
    finally:
        robot.close()


@pytest.mark.parametrize("object_xy", [(0.15, 0.25), (-0.1, 0.3), (0.05, 0.18)])
def test_sim_frames_seeded_at_the_true_centres(sim, object_xy) -> None:
    from pointing.setup.build_vision import vision_params

    robot, cfg = sim
    params = vision_params(cfg)
    seg = {"min_area_px": params.min_area_px, "kernel_px": params.kernel_px}
    robot.truth.place_object(np.array(object_xy))
    image = robot.camera.read().image
    hand, obj = propose_pair(image, robot.truth.fingertip_px(), robot.truth.object_px(), **seg)
    for proposal, default in ((hand, params.hand), (obj, params.object)):
        truth = check(image, default, **seg)
        assert truth.ok, truth.message
        iou = range_iou(image, proposal.colour, truth.mask)
        assert iou >= 0.9 and proposal.n_regions == 1, (proposal.check.message, iou)
    assert overlap(hand, obj).ok
