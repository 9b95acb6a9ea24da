"""The public API (`import pointing`): one unit for angles that cannot be passed wrong, the
sim opened by name as a context manager, and every public name documented."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

import pointing
from hal.config_error import ConfigError


@pytest.fixture(scope="module")
def robot():
    with pointing.open_robot("sim", seed=3) as opened:
        yield opened


def test_a_bare_number_is_refused_and_the_arm_does_not_move(robot) -> None:
    before = robot.joints()
    for j1, j2 in ((1.57, 2.0), (95, pointing.Degrees(150)), (pointing.Degrees(95), np.float64(150))):
        with pytest.raises(TypeError, match="no unit"):
            robot.move_to(j1, j2)
    assert robot.joints() == pytest.approx(before)


def test_a_move_in_degrees_arrives_and_says_whether_it_was_clipped(robot) -> None:
    move = robot.move_to(pointing.Degrees(95), pointing.Degrees(150))
    assert not move.clipped and move.reached == pytest.approx((95, 150), abs=0.5)
    assert isinstance(robot.joints().j1, pointing.Degrees)
    clipped = robot.move_to(pointing.Degrees(200), pointing.Degrees(150))
    assert clipped.clipped and clipped.reasons and clipped.reached.j1 == pytest.approx(110, abs=0.5)


def test_detect_finds_the_object_where_the_simulator_put_it(robot) -> None:
    robot.move_to(pointing.Degrees(90), pointing.Degrees(120))
    robot.place_object(0.05, 0.42)
    seen = robot.detect()
    truth = robot.hal.truth.object_px()
    assert seen.object_px is not None and seen.hand_px is not None
    assert math.dist(seen.object_px, truth) < 1.0


def test_degrees_are_finite_numbers_and_convert_both_ways() -> None:
    assert pointing.Degrees.from_radians(math.pi / 2) == pytest.approx(90)
    assert pointing.Degrees(180).radians == pytest.approx(math.pi)
    with pytest.raises(ValueError, match="finite"):
        pointing.Degrees(math.nan)
    assert pointing.Degrees(np.float64(90)) == 90 and pointing.Degrees(np.int64(90)) == 90
    with pytest.raises(TypeError):
        pointing.Degrees("90")  # type: ignore[arg-type]


def test_an_unknown_backend_or_key_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="no such backend"):
        pointing.open_robot("simm")
    with pytest.raises(ConfigError, match="episods"):
        pointing.load_config(learner={"episods": 3})


def _public_callables():
    for name in pointing.__all__:
        if name == "__version__":
            continue
        obj = getattr(pointing, name)
        yield name, obj
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if isinstance(member, classmethod):
                    member = member.__func__
                if not attr.startswith("_") and (inspect.isfunction(member) or isinstance(member, property)):
                    yield f"{name}.{attr}", member


@pytest.mark.parametrize(("name", "obj"), list(_public_callables()), ids=lambda v: v if isinstance(v, str) else "")
def test_every_public_name_is_documented(name, obj) -> None:
    doc = inspect.getdoc(obj.fget if isinstance(obj, property) else obj)
    assert doc, f"{name} has no docstring"
    function = obj if inspect.isfunction(obj) else None
    if function is not None and inspect.signature(function).parameters.keys() - {"self", "cls"}:
        assert "Args:" in doc, f"{name}: parameters undocumented"
    if function is not None and function.__name__ in {"open_robot", "run", "evaluate", "replay", "sweep",
                                                      "load_config", "move_to", "detect", "joints", "frame",
                                                      "place_object"}:
        assert "Raises:" in doc, f"{name}: what it raises is undocumented"
