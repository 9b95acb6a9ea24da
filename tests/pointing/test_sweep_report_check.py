"""`pointing sweep --report` on a sweep.json of the schema that the sweep could not have
written (edited by hand, pasted from two sweeps): it reports it or refuses it with one line
naming the file and the field, never an internal error."""

from __future__ import annotations

import copy
import json
import math
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from hal.config_schema import ConfigError, validate
from pointing.cli.main import main
from pointing.sweep import report
from pointing.sweep.plan import SweptConfig
from pointing.sweep.targets import MEASURES, TARGETS

STATUSES = ("made", "resumed", "skipped", "failed")
# Labels and paths as file names may have them: markup brackets, mathtext dollars, a newline.
names = st.text(st.sampled_from("ab-_.$[]/\\ {}^\n"), min_size=1, max_size=12)
numbers = st.floats(allow_nan=False, allow_infinity=False)
small = st.floats(-1e6, 1e6, allow_nan=False)
ints = st.integers(-(2**40), 2**40)


@st.composite
def documents(draw: Any) -> dict[str, Any]:
    """A sweep.json as `report.document` writes it, of a few configs, seeds and runs."""
    labels = draw(st.lists(names, min_size=1, max_size=3, unique=True))
    configs = [SweptConfig(None, label, draw(st.text(max_size=8)), "") for label in labels]
    seeds = draw(st.lists(st.integers(0, 2**32 - 1), min_size=1, max_size=4, unique=True))
    runs = []
    for label in labels:
        for seed in seeds:
            status = draw(st.sampled_from((*STATUSES, None)))  # None: not made yet
            if status is None:
                continue
            measures = None if status == "failed" else {m: draw(st.none() | small) for m in MEASURES}
            runs.append({"config": label, "seed": seed, "directory": draw(names), "log": draw(names),
                         "status": status, "exit_code": draw(st.none() | st.integers(-64, 255)),
                         "error": draw(st.none() | st.text(max_size=20)),
                         "evaluation": draw(st.none() | st.dictionaries(st.text(max_size=5), small, max_size=2)),
                         "measures": measures})
    return report.document(configs, seeds, runs)


def _tables(doc: dict[str, Any]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The tables an edit can reach: those of fixed keys (a run, a config, an aggregate, a
    spread, a share) and those whose keys are free (measures, evaluations, the aggregate)."""
    fixed: list[dict[str, Any]] = [*doc["runs"], *doc["configs"]]
    free: list[dict[str, Any]] = [doc["aggregate"], doc["bootstrap"]]
    free += [t for r in doc["runs"] for t in (r["measures"], r["evaluation"]) if t]
    for a in doc["aggregate"].values():
        fixed += [a, *a["measures"].values(), *a["targets"].values()]
        free += [a["measures"], a["targets"]]
    return fixed, free


@st.composite
def edits(draw: Any, doc: dict[str, Any]) -> dict[str, Any]:
    """`doc` with one to four edits that keep it of the schema: a value changed to another the
    schema takes there, a key of a free table dropped or added (as a copy of one of its
    values), a run copied or removed, the seeds replaced."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 4))):
        fixed, free = _tables(doc)
        kind = draw(st.sampled_from(("value", "value", "drop", "add", "copy_run", "drop_run", "seeds")))
        if kind == "seeds":
            doc["seeds"] = draw(st.lists(st.integers(-5, 2**40), max_size=4))
        elif kind == "copy_run" and doc["runs"]:
            doc["runs"].append(copy.deepcopy(draw(st.sampled_from(doc["runs"]))))
        elif kind == "drop_run" and doc["runs"]:
            doc["runs"].pop(draw(st.integers(0, len(doc["runs"]) - 1)))
        elif kind == "drop":
            table = draw(st.sampled_from(free))
            if table:
                table.pop(draw(st.sampled_from(sorted(table))))
        elif kind == "add":
            table = draw(st.sampled_from(free))
            if table:
                value = copy.deepcopy(table[draw(st.sampled_from(sorted(table)))])
                table[draw(st.sampled_from((*MEASURES, *sorted(doc["aggregate"]), "x")) | names)] = value
        else:
            table = draw(st.sampled_from(fixed))
            key = draw(st.sampled_from(sorted(table)))
            table[key] = draw(_like(key, table[key]))
    return doc


def _like(key: str, value: Any) -> st.SearchStrategy[Any]:
    """Another value the schema takes where `value` is."""
    if key == "status":
        return st.sampled_from(STATUSES)
    if key == "source":
        return st.sampled_from(("paper", "ours"))
    if key in ("config", "label", "directory", "log", "config_hash", "target"):
        return names
    if key == "error":
        return st.none() | st.text(max_size=10)
    if key == "ci95":
        return st.none() | st.tuples(numbers, numbers).map(list)
    if key == "evaluation":
        return st.none() | st.dictionaries(st.text(max_size=5), numbers, max_size=2)
    if key == "measures":
        return st.none() | st.fixed_dictionaries({m: st.none() | numbers for m in MEASURES})
    if key == "exit_code":
        return st.none() | ints
    if key in ("seed", "n", "runs", "finished", "failed", "met", "of"):
        return ints
    if isinstance(value, dict):
        return st.just(value)  # an aggregate's tables change key by key, not whole
    return st.none() | numbers  # mean, std, min, max, share


def _report(doc: dict[str, Any], capsys: pytest.CaptureFixture[str], tmp_path: Path) -> tuple[int, list[str], Path]:
    """`pointing sweep --report` on `doc`: its exit code, its stderr's lines, its folder (one
    of its own under `tmp_path`, which hypothesis's examples share)."""
    folder = Path(tempfile.mkdtemp(prefix="report-", dir=tmp_path))
    (folder / report.FILE).write_text(json.dumps(doc))
    code = main(["sweep", "--report", str(folder)])
    said = capsys.readouterr()
    (folder / "stdout").write_text(said.out)
    return code, said.err.strip().splitlines(), folder


def _reported_or_refused(code: int, err: list[str], folder: Path) -> None:
    if code == 0:
        assert err == [] and (folder / report.PICTURE).read_bytes()[:4] == b"\x89PNG"
    else:
        # one line naming the file (and after it the field, where the fault is in one)
        assert code == 2 and len(err) == 1, err
        assert err[0].startswith(f"pointing: error: {folder / report.FILE}: "), err


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(documents())
def test_what_the_sweep_writes_is_reported(capsys, tmp_path, doc):
    code, err, folder = _report(doc, capsys, tmp_path)
    assert (code, err) == (0, []), err
    assert (folder / report.PICTURE).is_file()


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_an_edited_sweep_json_is_reported_or_refused_naming_the_field(capsys, tmp_path, data):
    doc = data.draw(edits(data.draw(documents())))
    try:
        validate(report.SweepFile, doc, "x")
    except ConfigError:
        return  # an edit the schema refuses (a key it does not have), as before: not this test's
    code, err, folder = _report(doc, capsys, tmp_path)
    event("reported" if code == 0 else "refused")  # --hypothesis-show-statistics: both are reached
    _reported_or_refused(code, err, folder)


def _one() -> dict[str, Any]:
    runs = [{"config": "quick-1", "seed": s, "directory": f"d{s}", "log": f"l{s}", "status": "made", "exit_code": 0,
             "error": None, "evaluation": {"reach_success_rate": 1.0}, "measures": dict.fromkeys(MEASURES, 0.5 + s)}
            for s in (0, 1)]
    return report.document([SweptConfig(Path("quick.toml"), "quick-1", "h", "")], [0, 1], runs)


def _set(path: str, value: Any) -> Any:
    def edit(doc: dict[str, Any]) -> None:
        *parents, last = path.split("/")
        table = doc
        for part in parents:
            table = table[int(part)] if isinstance(table, list) else table[part]
        if value is KeyError:
            del table[last]
        else:
            table[last] = value
    return edit


@pytest.mark.parametrize(("edit", "field"), [
    (_set("runs/0/measures/reach_success_rate", KeyError), "runs[0].measures: has no measure 'reach_success_rate'"),
    (_set("aggregate/quick-1", KeyError), "aggregate: has no config 'quick-1'"),
    (_set("runs/1/config", "other-2"), "runs[1].config: 'other-2' is none of the labels in configs"),
    (_set("aggregate/quick-1/finished", 3), "aggregate.quick-1.finished: = 3, but the config's runs say 2"),
    (_set("aggregate/quick-1/measures/reach_success_rate/n", 1), "aggregate.quick-1.measures.reach_success_rate.n"),
    (_set("aggregate/quick-1/measures/neurons_final/ci95", None), "neurons_final.ci95: is null with n = 2"),
    (_set("aggregate/quick-1/targets/reach_success_rate/met", 5), "reach_success_rate.met: = 5, outside [0, of = 2]"),
    (_set("runs/0/status", "failed"), "runs[0].measures: is given for a run whose status is 'failed'"),
    (_set("seeds", [0, 1, 1]), "seeds[2]: seed 1 is listed twice"),
    (_set("seeds", []), "seeds: is empty"),
    (_set("runs/0/measures/neurons_final", 1e308), "runs[0].measures.neurons_final: = 1e+308 lies beyond"),
])
def test_inconsistent_documents_are_refused_naming_the_field(tmp_path, capsys, edit, field):
    doc = _one()
    edit(doc)
    code, err, folder = _report(doc, capsys, tmp_path)
    assert code == 2 and len(err) == 1 and err[0].startswith(f"pointing: error: {folder / report.FILE}: "), err
    assert field in err[0], err


@pytest.mark.parametrize("text", ['{"version": NaN}', '{"version": 1e999}', "[1, 2]"])
def test_a_file_that_is_not_a_sweeps_json_is_refused_naming_it(capsys, tmp_path, text):
    folder = tmp_path
    (folder / report.FILE).write_text(text)
    assert main(["sweep", "--report", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"pointing: error: {folder / report.FILE}: "), err


@pytest.mark.parametrize("edit", [
    _set("runs/0/evaluation", {}),  # not read by the report: the measures are
    _set("seeds", [0, 1, 2**40]),  # no list is built from the range they span
    _set("aggregate/quick-1/measures/reach_success_rate/mean", 7.0),  # outside its interval: drawn as it is
    lambda doc: _relabel(doc, "[/bold]$x^{$"),  # markup and mathtext, as a file's stem may have them
])
def test_odd_but_consistent_documents_are_reported(capsys, tmp_path, edit):
    doc = _one()
    edit(doc)
    code, err, folder = _report(doc, capsys, tmp_path)
    assert (code, err) == (0, []) and (folder / report.PICTURE).is_file()
    assert "runs finished / failed" in (folder / "stdout").read_text()


def _relabel(doc: dict[str, Any], label: str) -> None:
    old = doc["configs"][0]["label"]
    doc["configs"][0].update(label=label, config=f"{label}.toml")
    doc["aggregate"][label] = doc["aggregate"].pop(old)
    for run in doc["runs"]:
        run["config"] = label


def test_an_interval_that_ends_an_ulp_inside_its_mean_is_drawn(tmp_path):
    # the bootstrap sums its resamples in another order than the mean: equal values can do this
    doc = _one()
    doc["aggregate"]["quick-1"]["measures"]["reach_success_rate"].update(mean=math.nextafter(0.1, 1), ci95=[0.1, 0.1])
    assert report.picture(doc, tmp_path).is_file()


def _cells(line: str) -> list[str]:
    """A Markdown table row's cells, as GitHub reads them: a backslash escapes the next character."""
    assert line.startswith("| ") and line.endswith(" |"), line
    cells, cell, chars = [], "", iter(line[2:-2])
    for char in chars:
        if char == "\\":
            cell += next(chars)
        elif char == "|":
            assert cell.endswith(" "), line
            cells.append(cell[:-1])
            cell = next(chars)
            assert cell == " ", line
            cell = ""
        else:
            cell += char
    return [*cells, cell]


@settings(max_examples=8, deadline=None)
@given(documents(), st.booleans())
def test_the_markdown_table_holds_the_reports_rows_cell_for_cell(doc, targets_only):
    lines = report.markdown(doc, targets_only=targets_only).splitlines()
    names = [c["config"] for c in doc["configs"]]
    if len(set(names)) < len(names):
        names = [c["label"] for c in doc["configs"]]
    table, (blank, footer) = lines[:-2], lines[-2:]
    assert _cells(table[0]) == ["measure", *[name.replace("\n", " ") for name in names]]
    assert _cells(table[1]) == ["---", *["---:"] * len(names)]
    rows = [_cells(line) for line in table[2:]]
    aggregates = [doc["aggregate"][c["label"]] for c in doc["configs"]]
    assert rows[0][1:] == [f"{a['finished']} / {a['failed']}" for a in aggregates]
    measures = [] if targets_only else list(MEASURES)
    assert [row[0] for row in rows[1:len(measures) + 1]] == measures
    assert len(rows) == 1 + len(measures) + len(TARGETS) and all(len(row) == len(names) + 1 for row in rows)
    assert blank == "" and footer.startswith("sweep: seeds ") and f"{len(doc['runs'])} runs" in footer


def test_markdown_comes_with_report_only(capsys, tmp_path):
    assert main(["sweep", "--markdown", "--seeds", "0", "--out", str(tmp_path / "s")]) == 2
    assert capsys.readouterr().err.strip() == (
        "pointing: error: --markdown: only with --report DIR (it prints that sweep's table as Markdown)")
