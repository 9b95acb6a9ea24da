"""One benchmark's machine-readable result, written by a script's `--json PATH`.

`run_all.py` runs each script in a subprocess and reads this file back, so the scripts keep
their human output on the terminal and the runner never parses it. A result is a few rows
(what is compared, the baseline, the measurement, their ratio) for the benchmarks page's table, and
the key figures as plain numbers for whoever wants more than the table.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

Figure = float | int | str


@dataclass(frozen=True)
class Row:
    """One comparison. `baseline` and `measured` are the benchmark's own wording, value and
    unit included; `ratio` is always measured / baseline, so one column reads one way."""

    compared: str
    baseline: str
    measured: str
    ratio: float


@dataclass(frozen=True)
class Result:
    benchmark: str  # the script's name, without .py
    rows: tuple[Row, ...]
    figures: dict[str, Figure] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Result:
        return cls(str(data["benchmark"]), tuple(Row(**row) for row in data["rows"]),
                   dict(data.get("figures", {})))


def add_json_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", type=Path, default=None, metavar="PATH",
                        help="also write the result as JSON to PATH (what benchmarks/run_all.py reads)")


def write(path: Path | None, result: Result) -> None:
    """The result to `path`, if one was asked for."""
    if path is not None:
        path.write_text(json.dumps(result.to_json(), indent=2) + "\n", encoding="utf-8")


def read(path: Path) -> Result:
    return Result.from_json(json.loads(path.read_text(encoding="utf-8")))
