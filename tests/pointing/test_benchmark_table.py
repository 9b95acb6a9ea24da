"""The benchmark table of docs/benchmarks.md (benchmarks/page_table.py): what is outside the markers is
kept byte for byte, the block is replaced whole, and a page without its markers is refused."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "page_table.py"
_spec = importlib.util.spec_from_file_location("page_table", _PATH)
assert _spec is not None and _spec.loader is not None
page_table = importlib.util.module_from_spec(_spec)
sys.modules["page_table"] = page_table  # dataclasses look their module up by name
_spec.loader.exec_module(page_table)

BEGIN, END = page_table.BEGIN, page_table.END
BEFORE = "# Title\n\n## Benchmarks\n\nProse before, kept.  \n\n"
AFTER = "\n\n* a bullet after, kept\n\n## Next section\n"
PAGE = f"{BEFORE}{BEGIN}\n_Not measured yet._\n{END}{AFTER}"


def row(benchmark="bench_x", compared="a vs b", ratio=0.5, **kw):
    fields = {"baseline": "b 2 ms", "measured": "a 1 ms", "commit": "abc1234", "date": "2026-12-15", **kw}
    return page_table.TableRow(benchmark, compared, ratio=ratio, **fields)


def test_the_block_between_the_markers_is_replaced_and_everything_else_kept():
    table = page_table.render([row(), row("bench_y", ratio=1.234567)])
    out = page_table.rewrite(PAGE, table)
    assert out.startswith(BEFORE + BEGIN + "\n") and out.endswith("\n" + END + AFTER)
    assert "_Not measured yet._" not in out
    inside = out[out.index(BEGIN) + len(BEGIN):out.index(END)]
    assert inside == f"\n{table}\n"
    assert "| bench_y | a vs b | b 2 ms | a 1 ms | 1.23 | abc1234 | 2026-12-15 |" in inside


def test_rewriting_twice_with_the_same_table_changes_nothing():
    table = page_table.render([row()])
    once = page_table.rewrite(PAGE, table)
    assert page_table.rewrite(once, table) == once


def test_a_new_table_replaces_the_old_whole():
    first = page_table.rewrite(PAGE, page_table.render([row("old_one"), row("old_two")]))
    second = page_table.rewrite(first, page_table.render([row("new_one")]))
    assert "old_one" not in second and "old_two" not in second and "new_one" in second


@pytest.mark.parametrize("text, says", [
    ("no markers at all\n", f"{BEGIN} appears 0 times; {END} appears 0 times"),
    (f"{BEGIN}\nonly the beginning\n", f"{END} appears 0 times"),
    (f"{BEGIN}\n{BEGIN}\n{END}\n", f"{BEGIN} appears 2 times"),
    (f"{END}\nreversed\n{BEGIN}\n", f"{END} comes before {BEGIN}"),
])
def test_markers_missing_repeated_or_reversed_are_refused_by_name(text, says):
    with pytest.raises(page_table.MarkersError) as caught:
        page_table.rewrite(text, page_table.render([row()]))
    assert says in str(caught.value)


def test_the_table_has_every_column_and_one_line_per_row_in_order():
    lines = page_table.render([row("first"), row("second")]).splitlines()
    assert lines[0] == ("| benchmark | what is compared | baseline | measured | ratio (measured / baseline) "
                        "| commit | date |")
    assert lines[1] == "| --- | --- | --- | --- | --- | --- | --- |"
    assert [line.split(" | ")[0] for line in lines[2:]] == ["| first", "| second"]


def test_a_pipe_or_a_newline_in_a_cell_cannot_break_the_table():
    line = page_table.render([row(compared="a | b\nover two lines")]).splitlines()[2]
    assert "a \\| b over two lines" in line
    assert line.count(" | ") == len(page_table.COLUMNS) - 1


@pytest.mark.parametrize("ratio, shown", [(0.0224676, "0.0225"), (26.04, "26"), (0.0, "0"),
                                          (math.nan, "-"), (math.inf, "-")])
def test_ratios_are_shown_to_three_significant_digits(ratio, shown):
    assert page_table.ratio_text(ratio) == shown


def test_the_benchmarks_page_holds_one_table_that_run_all_rewrites():
    """`benchmarks/run_all.py --write-docs` rewrites docs/benchmarks.md: it holds the markers
    once, and the table between them has the columns render() writes."""
    page = (Path(__file__).resolve().parents[2] / "docs" / "benchmarks.md").read_text(encoding="utf-8")
    begin, end = page_table.check(page)
    header = page[begin:end].strip().splitlines()[0]
    assert header == page_table.render([row()]).splitlines()[0]
    run_all = (_PATH.parent / "run_all.py").read_text(encoding="utf-8")
    assert 'ROOT / "docs" / "benchmarks.md"' in run_all
