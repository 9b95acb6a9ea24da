"""The benchmark table of docs/benchmarks.md: rendered from measured rows, put between its two markers.

Pure text in, text out, so the rewriting is tested without running a benchmark
(tests/pointing/test_benchmark_table.py). Everything outside the markers is kept byte for
byte; what is between them is replaced whole, so the table never mixes two runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

BEGIN = "<!-- benchmarks:begin -->"
END = "<!-- benchmarks:end -->"
COLUMNS = ("benchmark", "what is compared", "baseline", "measured", "ratio (measured / baseline)",
           "commit", "date")


class MarkersError(ValueError):
    """The page does not hold exactly one begin marker followed by one end marker."""


@dataclass(frozen=True)
class TableRow:
    benchmark: str
    compared: str
    baseline: str
    measured: str
    ratio: float
    commit: str
    date: str  # ISO date the benchmark was measured on


def _cell(text: str) -> str:
    # A pipe would end the cell and a newline the row: Markdown tables have no quoting.
    return " ".join(text.split()).replace("|", "\\|")


def ratio_text(ratio: float) -> str:
    return "-" if not math.isfinite(ratio) else f"{ratio:.3g}"


def render(rows: Sequence[TableRow]) -> str:
    """A Markdown table, one line per row, in the order given."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + " --- |" * len(COLUMNS)]
    for r in rows:
        cells = (r.benchmark, r.compared, r.baseline, r.measured, ratio_text(r.ratio), r.commit, r.date)
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines)


def check(page: str) -> tuple[int, int]:
    """Where the block between the markers starts and ends; MarkersError unless the page
    holds exactly one begin marker followed by exactly one end marker."""
    counts = {marker: page.count(marker) for marker in (BEGIN, END)}
    wrong = [f"{marker} appears {n} times" for marker, n in counts.items() if n != 1]
    if wrong:
        raise MarkersError(f"the page needs exactly one {BEGIN} and one {END} around the benchmark "
                           f"table: {'; '.join(wrong)}")
    begin, end = page.index(BEGIN) + len(BEGIN), page.index(END)
    if end < begin:
        raise MarkersError(f"{END} comes before {BEGIN} in the page")
    return begin, end


def rewrite(page: str, table: str) -> str:
    """`page` with everything between the markers replaced by `table` (markers kept)."""
    begin, end = check(page)
    return f"{page[:begin]}\n{table.strip()}\n{page[end:]}"
