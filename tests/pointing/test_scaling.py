"""Scalers between pixels / radians and the MRAN's units, and the sensorimotor map built on them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hal.config_schema import ConfigError
from pointing.learner.mran import MRAN
from pointing.learner.scaling import BoxScaler, RangeScaler
from pointing.learner.sensorimotor import SensorimotorMap

finite = st.floats(-1e4, 1e4, allow_nan=False)


@st.composite
def boxes(draw):
    x0, y0 = draw(finite), draw(finite)
    w, h = draw(st.floats(1.0, 1e4)), draw(st.floats(1.0, 1e4))
    return (x0, y0, x0 + w, y0 + h)


def test_box_corners_and_centre() -> None:
    s = BoxScaler(100, 50, 500, 450)
    np.testing.assert_allclose(s.transform([100, 50]), [-1, -1])
    np.testing.assert_allclose(s.transform([500, 450]), [1, 1])
    np.testing.assert_allclose(s.transform([300, 250]), [0, 0])
    np.testing.assert_allclose(s.transform([[100, 450], [500, 50]]), [[-1, 1], [1, -1]])
    np.testing.assert_allclose(s.transform([700, 250]), [2, 0])  # unclipped outside the box
    assert s.box == (100, 50, 500, 450)


@given(boxes(), finite, finite)
def test_box_round_trip(box, x, y) -> None:
    s = BoxScaler(*box)
    p = np.array([x, y])
    np.testing.assert_allclose(s.inverse(s.transform(p)), p, rtol=1e-9, atol=1e-6)


@given(boxes(), st.floats(-1, 1), st.floats(-1, 1))
def test_box_inverse_lands_inside_the_box(box, u, v) -> None:
    s = BoxScaler(*box)
    p = s.inverse([u, v])
    assert box[0] - 1e-6 <= p[0] <= box[2] + 1e-6 and box[1] - 1e-6 <= p[1] <= box[3] + 1e-6


def test_box_around_points() -> None:
    s = BoxScaler.around(np.array([[1.0, 5.0], [3.0, 2.0], [2.0, 9.0]]), margin=1.0)
    assert s.box == (0.0, 1.0, 4.0, 10.0)


@pytest.mark.parametrize("box", [(0, 0, 0, 10), (0, 10, 10, 0), (0, 0, math.inf, 1), (math.nan, 0, 1, 1)])
def test_bad_boxes_are_refused(box) -> None:
    with pytest.raises(ValueError, match="box"):
        BoxScaler(*box)


LIMITS = ((math.radians(30), math.radians(110)), (math.radians(60), math.radians(180)))


def test_range_ends_and_clip() -> None:
    s = RangeScaler(LIMITS)
    np.testing.assert_allclose(s.transform([LIMITS[0][0], LIMITS[1][1]]), [0, 1])
    np.testing.assert_allclose(s.transform([math.radians(70), math.radians(120)]), [0.5, 0.5])
    corners = [[LIMITS[0][0], LIMITS[1][0]], [LIMITS[0][1], LIMITS[1][1]]]
    np.testing.assert_allclose(s.inverse([[0, 0], [1, 1]]), corners)
    np.testing.assert_allclose(s.clip([0.0, 4.0]), [LIMITS[0][0], LIMITS[1][1]])


@dataclass(frozen=True)
class Limits:  # duck-typed like hal.spec.JointLimits; the learner does not import hal
    lower: float
    upper: float


def test_range_accepts_objects_with_lower_and_upper() -> None:
    s = RangeScaler([Limits(*LIMITS[0]), Limits(*LIMITS[1])])
    assert s.limits == LIMITS


@given(st.lists(st.tuples(finite, st.floats(1e-3, 1e3)), min_size=1, max_size=6), st.data())
def test_range_round_trip(ranges, data) -> None:
    limits = [(lo, lo + span) for lo, span in ranges]
    s = RangeScaler(limits)
    q = np.array([data.draw(st.floats(lo, hi)) for lo, hi in limits])
    u = s.transform(q)
    assert np.all(u >= -1e-9) and np.all(u <= 1 + 1e-9)
    np.testing.assert_allclose(s.inverse(u), q, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("limits", [[], [(1.0, 1.0)], [(2.0, 1.0)], [(0.0, math.inf)]])
def test_bad_ranges_are_refused(limits) -> None:
    with pytest.raises(ValueError):
        RangeScaler(limits)


# --- the sensorimotor map ----------------------------------------------------------------------

L1, L2 = 0.14, 0.20
PX_PER_M = 1000.0  # a linear top-down camera: 1 mm per pixel, origin at (320, 40)


def hand_px(q: np.ndarray) -> np.ndarray:
    j1, j2 = q[..., 0], q[..., 1]
    f = j1 + math.pi - j2
    xy = np.stack([L1 * np.cos(j1) + L2 * np.cos(f), L1 * np.sin(j1) + L2 * np.sin(f)], axis=-1)
    return xy * PX_PER_M + np.array([320.0, 40.0])


def workspace_box() -> tuple[float, float, float, float]:
    g = np.stack(np.meshgrid(np.linspace(*LIMITS[0], 81), np.linspace(*LIMITS[1], 81)), -1).reshape(-1, 2)
    return BoxScaler.around(hand_px(g)).box


def babbled_map(n: int, seed: int = 0) -> SensorimotorMap:
    smap = SensorimotorMap(MRAN(), workspace_box(), LIMITS)
    rng = np.random.default_rng(seed)
    for q in rng.uniform([lo for lo, _ in LIMITS], [hi for _, hi in LIMITS], size=(n, 2)):
        smap.partial_fit(hand_px(q), q)
    return smap


def test_sensorimotor_map_learns_to_reach_in_pixels() -> None:
    smap = babbled_map(600)
    assert 10 <= smap.n_units <= 30
    rng = np.random.default_rng(7)
    q = rng.uniform([lo for lo, _ in LIMITS], [hi for _, hi in LIMITS], size=(500, 2))
    predicted = smap.predict(hand_px(q))
    reach_px = np.linalg.norm(hand_px(predicted) - hand_px(q), axis=1)
    assert np.median(reach_px) < 15.0  # mm, with the pixels 1 mm apart
    one = smap.predict(hand_px(q[0]))
    assert one.shape == (2,)
    np.testing.assert_allclose(one, predicted[0])


def test_sensorimotor_predictions_are_clipped_to_the_joint_limits() -> None:
    smap = babbled_map(100)
    far = np.array([[5000.0, 5000.0], [-5000.0, -5000.0], [320.0, -3000.0]])
    q = smap.predict(far)
    lower = np.array([lo for lo, _ in LIMITS])
    upper = np.array([hi for _, hi in LIMITS])
    assert np.all(q >= lower) and np.all(q <= upper)
    smap.mran.bias_[:] = [5.0, -5.0]  # an output far outside [0, 1]
    np.testing.assert_allclose(smap.predict(far[0]), [upper[0], lower[1]])


def test_sensorimotor_save_load_round_trip(tmp_path) -> None:
    smap = babbled_map(200)
    smap.save(tmp_path / "map.npz")
    back = SensorimotorMap.load(tmp_path / "map.npz")
    assert back.inputs.box == smap.inputs.box and back.outputs.limits == smap.outputs.limits
    targets = np.random.default_rng(3).uniform([150, 40], [600, 400], size=(300, 2))
    np.testing.assert_array_equal(back.predict(targets), smap.predict(targets))


def test_sensorimotor_arrays_round_trip_in_memory() -> None:
    # the checkpoint stores these arrays inside its own .npz
    smap = babbled_map(100)
    back = SensorimotorMap.from_arrays(smap.to_arrays(), "checkpoint.npz")
    targets = np.random.default_rng(4).uniform([150, 40], [600, 400], size=(50, 2))
    np.testing.assert_array_equal(back.predict(targets), smap.predict(targets))
    arrays = smap.to_arrays()
    del arrays["mran.theta"]
    with pytest.raises(ConfigError, match=r"^checkpoint\.npz: mran\.theta: missing$"):
        SensorimotorMap.from_arrays(arrays, "checkpoint.npz")


@pytest.mark.parametrize(
    "change,field",
    [
        (lambda a: a.pop("input_box"), "input_box: missing"),
        (lambda a: a.update(input_box=np.array([0.0, 0.0, 0.0, 1.0])), "input_box: needs x_min < x_max"),
        (lambda a: a.update(input_box=np.zeros(3)), "input_box: has shape (3,), expected (4,)"),
        (lambda a: a.update(joint_upper=np.zeros(3)), "joint_upper: has shape"),
        (lambda a: a.update(joint_upper=a["joint_lower"] - 1), "joint_upper: must exceed joint_lower"),
        (lambda a: a.update(joint_lower=np.zeros(0)), "joint_lower: is empty"),
        (lambda a: a.update(joint_lower=np.array([[0.0, 1.0]])), "joint_lower: has shape (1, 2), expected a 1-D"),
        (lambda a: a.update(joint_lower=np.array(["a", "b"])), "joint_lower: has dtype <U1, expected numbers"),
        (lambda a: a.update({"mran.n_outputs": np.array(3)}), "mran.theta: has 42 entries, not 3 + k * 6"),
        (lambda a: a.pop("mran.P"), "mran.P: missing"),
        (lambda a: a.update({"mran.theta": a["mran.theta"][:-1]}), "mran.theta"),
        (lambda a: a.update(extra=np.zeros(1)), "extra: not part of the format"),
        (lambda a: a.update({"mran.extra": np.zeros(1)}), "mran.extra: not part of the format"),
        (lambda a: a.update({"mran": np.zeros(1)}), "mran: not part of the format"),
    ],
)
def test_sensorimotor_load_refuses_tampered_files(tmp_path, change, field) -> None:
    arrays = babbled_map(50).to_arrays()
    change(arrays)
    path = tmp_path / "map.npz"
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(ConfigError) as info:
        SensorimotorMap.load(path)
    assert str(info.value).startswith(f"{path}: ") and field in str(info.value)


def test_sensorimotor_load_refuses_a_truncated_file(tmp_path) -> None:
    path = tmp_path / "map.npz"
    babbled_map(50).save(path)
    path.write_bytes(path.read_bytes()[:-200])
    with pytest.raises(ValueError, match="archive"):
        SensorimotorMap.load(path)


def test_an_mran_file_is_not_a_sensorimotor_file(tmp_path) -> None:
    MRAN().save(tmp_path / "m.npz")
    with pytest.raises(ConfigError, match=r"format: Input should be 'pointing\.sensorimotor'"):
        SensorimotorMap.load(tmp_path / "m.npz")


def test_a_joint_at_its_limit_trains_as_at_the_limit_or_a_band_beyond() -> None:
    smap = babbled_map(100)
    seen: list[np.ndarray] = []
    fit = smap.mran.partial_fit
    smap.mran.partial_fit = lambda x, y, **kw: (seen.append(np.array(y)), fit(x, y, **kw))[1]  # type: ignore[method-assign]
    upper = np.array([hi for _, hi in LIMITS])
    band = math.radians(5.0)
    room = band / (upper[1] - LIMITS[1][0])  # the band past the limit, in output units
    x = hand_px(np.array([1.2, upper[1]]))
    at_limit = np.array([1.2, upper[1] - math.radians(2.0)])
    for bias, expected in ((0.5, "cap"), (None, "guess"), (-0.5, "stored")):
        if bias is None:  # a guess just past the limit, inside the band
            smap.mran.bias_[1] += 1.0 + room / 2 - smap.mran.predict(smap.inputs.transform(x))[1]
        else:
            smap.mran.bias_[:] = [0.0, bias]
        guess = smap.mran.predict(smap.inputs.transform(x))
        smap.partial_fit(x, at_limit, at_limit=band)
        want = {"cap": 1.0 + room, "guess": guess[1], "stored": smap.outputs.transform(at_limit)[1]}[expected]
        assert math.isclose(seen[-1][1], want, rel_tol=1e-12), expected
        assert seen[-1][0] == smap.outputs.transform(at_limit)[0]  # J1 is nowhere near a limit
    assert 1.0 < 1.0 + room / 2 < 1.0 + room
    smap.partial_fit(x, at_limit)  # off: the plain target
    assert seen[-1][1] == smap.outputs.transform(at_limit)[1]
    smap.mran.bias_[:] = [0.0, 0.5]  # a guess past the cap, which would train as the cap
    smap.partial_fit(x, at_limit, at_limit=band, limits=((True, True), (True, False)))
    assert seen[-1][1] == smap.outputs.transform(at_limit)[1]  # J2's upper limit left out: the plain target
    inside = np.array([1.2, upper[1] - math.radians(8.0)])
    smap.partial_fit(x, inside, at_limit=band)
    assert seen[-1][1] == smap.outputs.transform(inside)[1]  # 8 deg inside is not at the limit


def test_a_censored_limit_may_train_to_the_far_end_of_its_band() -> None:
    smap = babbled_map(100)
    seen: list[np.ndarray] = []
    fit = smap.mran.partial_fit
    smap.mran.partial_fit = lambda x, y, **kw: (seen.append(np.array(y)), fit(x, y, **kw))[1]  # type: ignore[method-assign]
    lower, upper = (np.array(side) for side in zip(*LIMITS))
    band = math.radians(5.0)
    room = band / (upper - lower)
    x = hand_px(np.array([1.2, upper[1]]))
    elbow = ((False, False), (False, True))
    for bias in (-0.5, 0.5):  # a guess short of the stored elbow, and one past the band's end
        smap.mran.bias_[:] = [0.0, bias]
        smap.partial_fit(x, np.array([1.2, upper[1] - math.radians(2.0)]), at_limit=band, band_end=elbow)
        assert math.isclose(seen[-1][1], 1.0 + room[1], rel_tol=1e-12)
    low_j1 = np.array([lower[0] + math.radians(1.0), upper[1] - math.radians(2.0)])
    smap.partial_fit(x, low_j1, at_limit=band, band_end=((True, False), (False, True)))
    assert math.isclose(seen[-1][0], -room[0], rel_tol=1e-12)  # the lower end, the other way
    smap.partial_fit(x, low_j1, at_limit=band, limits=elbow, band_end=((True, False), (False, True)))
    assert seen[-1][0] == smap.outputs.transform(low_j1)[0]  # a limit that does not censor has no band
    inside = np.array([1.2, upper[1] - math.radians(8.0)])
    smap.partial_fit(x, inside, at_limit=band, band_end=elbow)
    assert seen[-1][1] == smap.outputs.transform(inside)[1]  # 8 deg inside is not in the band
