"""`pointing sweep`'s grid and flags: seeds, config folders, and the one-line refusals."""

from __future__ import annotations

import json
import os
import sys
import tomllib
from pathlib import Path

import pytest
import tomli_w

from hal.config_schema import ConfigError
from pointing.cli.main import main
from pointing.setup.config import as_dict, load
from pointing.sweep import engines
from pointing.sweep.plan import parse_seeds, swept_configs, tasks


@pytest.mark.parametrize(("text", "seeds"), [
    ("0-31", list(range(32))),
    ("7", [7]),
    ("0,3,5-7", [0, 3, 5, 6, 7]),
    (" 2 , 0-1", [2, 0, 1]),
    ("4294967295", [2**32 - 1]),
])
def test_seeds_are_ranges_and_lists_in_the_order_given(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize(("text", "why"), [
    ("", "is not a seed or a range"),
    ("0-", "is not a seed or a range"),
    ("a-b", "is not a seed or a range"),
    ("-3", "is not a seed or a range"),
    ("1.5", "is not a seed or a range"),
    ("5-2", "runs backwards"),
    ("0-4294967296", "must lie in [0, 4294967296)"),
    ("0-3,2", "seed 2 is given twice"),
    ("0-20000", "more than 10000 seeds"),
])
def test_bad_seeds_are_refused_naming_the_flag(text, why):
    with pytest.raises(ConfigError) as caught:
        parse_seeds(text)
    assert str(caught.value).startswith("--seeds: ") and why in str(caught.value)


def test_configs_with_one_stem_get_folders_of_their_own(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first, second = tmp_path / "a" / "arm.toml", tmp_path / "b" / "arm.toml"
    first.write_text("[pointing]\neye_offset_m = 0.36\n")
    second.write_text("[pointing]\neye_offset_m = 0.38\n")
    configs = swept_configs([first, second, Path("defaults")])
    labels = [c.label for c in configs]
    assert labels[0].startswith("arm-") and labels[1].startswith("arm-") and labels[0] != labels[1]
    assert labels[2].startswith("defaults-") and configs[2].path is None
    planned = tasks(configs, [0, 1], tmp_path / "out")
    assert len({t.run_dir for t in planned}) == 6
    assert planned[1].run_dir == str((tmp_path / "out").resolve() / labels[0] / "seed-1")
    # every run is started with the sweep's own copy of its config, the defaults too
    assert planned[4].config == str((tmp_path / "out").resolve() / labels[2] / "config.toml")
    assert planned[4].seed == 0 and planned[0].config.endswith(f"{labels[0]}/config.toml")


def test_the_same_config_twice_is_refused(tmp_path):
    config = tmp_path / "arm.toml"
    config.write_text("[pointing]\neye_offset_m = 0.36\n")
    with pytest.raises(ConfigError, match=r"^--config: .*arm.toml: is the same configuration as .*arm.toml"):
        swept_configs([config, config])


def test_an_overlay_is_laid_over_every_config_key_by_key(tmp_path):
    arm = tmp_path / "arm.toml"
    arm.write_text("[pointing]\neye_offset_m = 0.36\n[learner]\nepisodes = 12\n")
    reading = tmp_path / "reading.toml"
    reading.write_text('[learner]\nat_limit_applies = "patterns"\n')
    over_arm, over_defaults = swept_configs([arm, Path("defaults")], reading)
    for swept, episodes, eye in ((over_arm, 12, 0.36), (over_defaults, 30, load(None).pointing.eye_offset_m)):
        ran = tomllib.loads(swept.resolved)  # what the runs are started with
        assert ran["learner"]["at_limit_applies"] == "patterns"
        assert (ran["learner"]["episodes"], ran["pointing"]["eye_offset_m"]) == (episodes, eye)
    assert over_arm.label.startswith("arm+reading-") and over_defaults.label.startswith("defaults+reading-")
    assert (over_arm.shown, over_defaults.shown) == (f"{arm} + {reading}", f"defaults + {reading}")
    # the overlay's config is another configuration than the arm's alone: runs of its own
    assert over_arm.config_hash != swept_configs([arm])[0].config_hash


def test_an_overlay_that_cannot_be_laid_over_a_config_is_refused_naming_both(tmp_path):
    reading = tmp_path / "reading.toml"
    reading.write_text("[learner]\nat_limit_aplies = \"all\"\n")
    with pytest.raises(ConfigError) as caught:
        swept_configs([Path("defaults")], reading)
    said = str(caught.value)
    assert said.startswith(f"{reading} (--with, over defaults): learner.at_limit_aplies") and "\n" not in said


@pytest.mark.parametrize(("argv", "flag"), [
    (["--seeds", "0-1", "--out", "OUT", "--with", "MISSING.toml"], "MISSING.toml"),
    (["--report", "OUT", "--with", "MISSING.toml"], "--with"),
    (["--seeds", "3-1", "--out", "OUT"], "--seeds"),
    (["--out", "OUT"], "--seeds"),
    (["--seeds", "0-1"], "--out"),
    (["--seeds", "0-1", "--out", "OUT", "--jobs", "0"], "--jobs"),
    (["--seeds", "0-1", "--out", "OUT", "--scheduler", "tcp://h:8786"], "--scheduler"),
    (["--seeds", "0-1", "--out", "OUT", "--engine", "dask", "--scheduler", "tcp://h:1", "--jobs", "2"], "--jobs"),
    (["--seeds", "0-1", "--out", "OUT", "--config", "MISSING.toml"], "MISSING.toml"),
    (["--report", "OUT", "--seeds", "0-1"], "--report"),
    (["--report", "OUT"], "sweep.json"),
])
def test_bad_flags_exit_2_with_one_line_naming_the_flag(tmp_path, capsys, argv, flag):
    argv = [str(tmp_path / a) if a in ("OUT", "MISSING.toml") else a for a in argv]
    assert main(["sweep", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pointing: error: ") and flag in err[0]
    assert not (tmp_path / "OUT").exists()


def test_an_unknown_engine_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as caught:
        main(["sweep", "--seeds", "0", "--out", "x", "--engine", "spark"])
    assert caught.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--engine" in err[0] and "'local', 'dask'" in err[0]


def test_the_dask_engine_without_dask_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` now raises ImportError
    with pytest.raises(ConfigError, match=r"^--engine: dask: .*'cluster'.*pointing-stack\[cluster\]"):
        engines.engine("dask", 2, None)


def test_the_local_engine_is_the_default_and_needs_no_dask(monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)
    local = engines.engine("local", None, None)
    assert isinstance(local, engines.Local) and local.slots == (os.cpu_count() or 1)


def test_a_finished_run_of_another_config_is_reported_not_counted(tmp_path, capsys):
    config = tmp_path / "arm.toml"
    config.write_text("[pointing]\neye_offset_m = 0.36\n")
    label = swept_configs([config])[0].label
    old = tmp_path / "out" / label / "seed-0"
    old.mkdir(parents=True)
    (old / "metrics.json").write_text(json.dumps({"finished": True, "evaluation": {}}))
    # as the run recorded it, from a build whose default physics rate was another
    (old / "config.toml").write_text(tomli_w.dumps(as_dict(load(config, {"seed": 0, "sim": {"physics_hz": 400}}))))
    assert main(["sweep", "--seeds", "0", "--config", str(config), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert f"pointing: failed: {label} seed 0: {old}: finished with other config values than this sweep's " \
           "(sim.physics_hz = 400 there, 200 now: its file was edited or this build's defaults changed)" in err
    doc = json.loads((tmp_path / "out" / "sweep.json").read_text())
    assert doc["runs"][0]["status"] == "failed" and doc["aggregate"][label]["finished"] == 0
