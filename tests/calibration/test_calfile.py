"""The calibration file: validated field by field, hashed, the previous one kept."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
import tomli_w

from calibration import calfile
from calibration.schema import Calibration, CoverCal, JointLimitsCal, RestCal
from hal.config_schema import ConfigError


def _calibration(**sections) -> Calibration:
    return Calibration(created="2026-12-13T10:00:00+00:00", devices={"backend": "sim", "arm": "sim-arm"}, **sections)


def _edit(path: Path, change) -> None:
    data = tomllib.loads(path.read_text())
    change(data)
    path.write_text(tomli_w.dumps(data))


@pytest.fixture
def written(tmp_path: Path) -> Path:
    path = tmp_path / "calibration.toml"
    calfile.write(path, _calibration(limits=JointLimitsCal(j1_deg=(30.0, 110.0), j2_deg=(60.0, 180.0)),
                                     cover=CoverCal(threshold_px=9.0)))
    return path


def test_written_file_reads_back_with_its_hash(written: Path) -> None:
    back = calfile.read(written)
    assert back.sha256 == calfile.content_hash(back) and len(back.sha256) == 64
    assert back.limits == JointLimitsCal(j1_deg=(30.0, 110.0), j2_deg=(60.0, 180.0))
    assert back.cover.threshold_px == 9.0 and back.rest is None


def test_hash_ignores_layout_but_not_content(written: Path) -> None:
    back = calfile.read(written)
    assert calfile.content_hash(back.model_copy(update={"sha256": "x"})) == back.sha256
    other = back.model_copy(update={"cover": CoverCal(threshold_px=9.5)})
    assert calfile.content_hash(other) != back.sha256


def test_previous_file_is_kept_beside_under_its_own_time(written: Path) -> None:
    first = written.read_text()
    kept = calfile.write(written, _calibration(cover=CoverCal(threshold_px=7.0)))
    assert kept is not None and kept.parent == written.parent and "2026-12-13T10-00-00" in kept.name
    assert kept.read_text() == first
    again = calfile.write(written, _calibration(cover=CoverCal(threshold_px=6.0)))
    assert again != kept and again.exists() and kept.read_text() == first
    assert calfile.read(written).cover.threshold_px == 6.0


def test_hand_edit_is_refused_naming_the_hash(written: Path) -> None:
    _edit(written, lambda d: d["cover"].update(threshold_px=12.0))
    with pytest.raises(ConfigError) as err:
        calfile.read(written)
    assert err.value.key == "sha256" and "edited by hand" in str(err.value) and str(written) in str(err.value)
    assert calfile.read(written, check_hash=False).cover.threshold_px == 12.0


@pytest.mark.parametrize("change, key, words", [
    (lambda d: d["limits"].update(j1_deg=[110.0, 30.0]), "limits.j1_deg", "lower end must be below"),
    (lambda d: d["limits"].update(j2_deg=[60.0, 190.0]), "limits.j2_deg", "[0, 180]"),
    (lambda d: d["cover"].update(threshold_px=-1.0), "cover.threshold_px", "greater than 0"),
    (lambda d: d["cover"].update(threshold_px="ten"), "cover.threshold_px", "number"),
    (lambda d: d["cover"].update(radius=3), "cover.radius", "unknown key (allowed: threshold_px)"),
    (lambda d: d.update(schema_version=2), "schema_version", "reads schema version 1"),
    (lambda d: d["devices"].pop("backend"), "devices", "backend"),
    (lambda d: d.update(rest={"pose_deg": [20.0, 70.0], "hand_px": [1.0, 2.0], "radius_px": 5.0}),
     "rest.pose_deg", "outside limits.j1_deg"),
    (lambda d: d.update(hand={"hue_deg": [20.0, 20.0], "saturation_min": 0.4, "value_min": 0.3,
                              "region_px": [1.0, 1.0], "area_px": 10}), "hand.hue_deg", "two different hues"),
])
def test_wrong_field_is_refused_naming_it(written: Path, change, key: str, words: str) -> None:
    _edit(written, change)
    with pytest.raises(ConfigError) as err:
        calfile.read(written, check_hash=False)
    assert err.value.key == key, str(err.value)
    assert words in err.value.problem and str(written) in str(err.value)


@pytest.mark.parametrize("content, words", [(b"schema_version = [", "malformed TOML"), (b"\xff\xfe", "UTF-8")])
def test_unreadable_file_is_refused(tmp_path: Path, content: bytes, words: str) -> None:
    path = tmp_path / "c.toml"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=words):
        calfile.read(path)
    with pytest.raises(ConfigError, match="file not found"):
        calfile.read(tmp_path / "missing.toml")


def test_rest_pose_must_lie_inside_the_file_limits() -> None:
    with pytest.raises(ValueError, match="rest.pose_deg"):
        _calibration(limits=JointLimitsCal(j1_deg=(30.0, 110.0), j2_deg=(60.0, 180.0)),
                     rest=RestCal(pose_deg=(120.0, 70.0), hand_px=(0.0, 0.0), radius_px=5.0))
