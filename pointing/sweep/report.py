"""sweep.json (written atomically, read back through one schema), its table and sweep.png."""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal, NoReturn

from rich.table import Table
from rich.text import Text

from hal.config_schema import ConfigError, Strict, validate
from hal.files import atomic_write_bytes, atomic_write_json
from pointing.sweep import aggregate
from pointing.sweep.plan import SweptConfig
from pointing.sweep.targets import EVALUATION, LEARNING, MEASURES, TARGETS

FILE = "sweep.json"
PICTURE = "sweep.png"
VERSION = 1
MAX_BYTES = 64 << 20  # a record is a few hundred bytes; a sweep of 10,000 runs stays far below
# No measure comes near it (rates, pixels, neurons, iterations), and the picture's axes
# overflow a float's range not far past it.
MAX_MAGNITUDE = 1e300


class RunRecord(Strict):
    config: str
    seed: int
    directory: str
    log: str
    status: Literal["made", "resumed", "skipped", "failed"]
    exit_code: int | None
    error: str | None
    evaluation: dict[str, Any] | None
    measures: dict[str, float | None] | None


class Spread(Strict):
    n: int
    mean: float | None
    std: float | None
    min: float | None
    max: float | None
    ci95: tuple[float, float] | None


class Share(Strict):
    source: Literal["paper", "ours"]
    target: str
    met: int
    of: int
    share: float | None


class Aggregate(Strict):
    runs: int
    finished: int
    failed: int
    measures: dict[str, Spread]
    targets: dict[str, Share]


class ConfigEntry(Strict):
    label: str
    config: str
    config_hash: str


class SweepFile(Strict):
    version: Literal[1]
    seeds: list[int]
    bootstrap: dict[str, float]
    configs: list[ConfigEntry]
    runs: list[RunRecord]
    aggregate: dict[str, Aggregate]


def document(configs: list[SweptConfig], seeds: list[int], runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Every run's record, in plan order, and each config's aggregate of them."""
    order = {(c.label, s): i for i, (c, s) in enumerate((c, s) for c in configs for s in seeds)}
    ordered = sorted(runs, key=lambda r: order.get((r["config"], r["seed"]), len(order)))
    return {
        "version": VERSION,
        "seeds": seeds,
        "bootstrap": {"resamples": aggregate.RESAMPLES, "confidence": aggregate.CONFIDENCE,
                      "seed": aggregate.BOOTSTRAP_SEED},
        "configs": [{"label": c.label, "config": c.shown, "config_hash": c.config_hash} for c in configs],
        "runs": ordered,
        "aggregate": {c.label: aggregate.aggregate([r for r in ordered if r["config"] == c.label]) for c in configs},
    }


def write(out: Path, doc: dict[str, Any]) -> Path:
    path = out / FILE
    atomic_write_json(path, doc)
    return path


def read(out: Path) -> dict[str, Any]:
    """A sweep.json, refused with one line naming it and what is wrong when it is not one:
    not a sweep's JSON, not of its schema, or of it but not what `document` writes (`check`).

    Raises ConfigError naming the file and, where there is one, the field."""
    path = out / FILE
    source = str(path)
    if not path.is_file():
        raise ConfigError(source, "--report", "no sweep.json here; run `pointing sweep --out DIR` first")
    if path.stat().st_size > MAX_BYTES:
        raise ConfigError(source, "", "is far larger than any sweep.json")
    try:
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ConfigError(source, "", f"is not a sweep's JSON ({type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise ConfigError(source, "", f"is not a sweep (a JSON {type(data).__name__}, expected an object)")
    doc = validate(SweepFile, data, source).model_dump(mode="json")
    check(doc, source)
    return doc


def check(doc: dict[str, Any], source: str) -> None:
    """What the table and the picture rely on, and the counts that must agree with the runs:
    a document of the schema that `document` could not have written (edited by hand, or cut
    and pasted from two sweeps) is refused, naming the first field that disagrees, instead
    of being drawn wrong or not at all. The spreads' values themselves are not recomputed:
    an older build's bootstrap or targets gave them, and the table shows them as written.

    Raises ConfigError(source, field, what is wrong)."""

    def refuse(key: str, problem: str) -> NoReturn:
        raise ConfigError(source, key, problem)

    seeds, labels = doc["seeds"], [c["label"] for c in doc["configs"]]
    if not seeds:
        refuse("seeds", "is empty; a sweep has at least one seed")
    if not labels:
        refuse("configs", "is empty; a sweep has at least one config")
    for key, values, what, field in (("seeds", seeds, "seed", ""), ("configs", labels, "label", ".label")):
        twice = _first_repeat(values)
        if twice is not None:
            refuse(f"{key}[{twice}]{field}", f"{what} {values[twice]!r} is listed twice")
    _same_keys(refuse, "aggregate", doc["aggregate"], labels, "config")
    known_seeds = set(seeds)
    by_label: dict[str, list[dict[str, Any]]] = {label: [] for label in labels}
    seen: set[tuple[str, int]] = set()
    for i, run in enumerate(doc["runs"]):
        where = f"runs[{i}]"
        if run["config"] not in by_label:
            refuse(f"{where}.config", f"{run['config']!r} is none of the labels in configs")
        if run["seed"] not in known_seeds:
            refuse(f"{where}.seed", f"{run['seed']} is none of the sweep's seeds")
        if (run["config"], run["seed"]) in seen:
            refuse(where, f"{run['config']} seed {run['seed']} is listed twice")
        seen.add((run["config"], run["seed"]))
        by_label[run["config"]].append(run)
        if (run["measures"] is None) != (run["status"] == "failed"):
            refuse(f"{where}.measures", f"is {'null' if run['measures'] is None else 'given'} for a run whose "
                                        f"status is {run['status']!r} (only a failed run has none)")
        if run["measures"] is not None:
            _same_keys(refuse, f"{where}.measures", run["measures"], MEASURES, "measure")
            _drawable(refuse, f"{where}.measures", run["measures"])
    for label, runs in by_label.items():
        _check_aggregate(refuse, f"aggregate.{label}", doc["aggregate"][label], runs)


Refuse = Callable[[str, str], NoReturn]


def _check_aggregate(refuse: Refuse, where: str, a: dict[str, Any], runs: list[dict[str, Any]]) -> None:
    finished = [r["measures"] for r in runs if r["measures"] is not None]
    for key, count in (("runs", len(runs)), ("finished", len(finished)), ("failed", len(runs) - len(finished))):
        if a[key] != count:
            refuse(f"{where}.{key}", f"= {a[key]}, but the config's runs say {count}")
    _same_keys(refuse, f"{where}.measures", a["measures"], MEASURES, "measure")
    for name, spread in a["measures"].items():
        n = sum(m[name] is not None for m in finished)
        here = f"{where}.measures.{name}"
        if spread["n"] != n:
            refuse(f"{here}.n", f"= {spread['n']}, but {n} of the config's finished runs give this measure")
        for key in ("mean", "min", "max", "ci95"):
            if (spread[key] is None) != (n == 0):
                refuse(f"{here}.{key}", f"is {'null' if spread[key] is None else 'given'} with n = {n}")
        _drawable(refuse, here, {k: v for k, v in spread.items() if k != "n"})
    _same_keys(refuse, f"{where}.targets", a["targets"], [t.measure for t in TARGETS], "target's measure")
    for name, share in a["targets"].items():
        here = f"{where}.targets.{name}"
        if share["of"] != len(finished):
            refuse(f"{here}.of", f"= {share['of']}, but {len(finished)} of the config's runs finished")
        if not 0 <= share["met"] <= share["of"]:
            refuse(f"{here}.met", f"= {share['met']}, outside [0, of = {share['of']}]")


def _first_repeat(values: list[Any]) -> int | None:
    seen: set[Any] = set()
    for i, value in enumerate(values):
        if value in seen:
            return i
        seen.add(value)
    return None


def _same_keys(refuse: Refuse, where: str, table: dict[str, Any], names: Sequence[str], what: str) -> None:
    missing = next((n for n in names if n not in table), None)
    if missing is not None:
        refuse(where, f"has no {what} {missing!r}")
    unknown = sorted(set(table) - set(names))
    if unknown:
        refuse(f"{where}.{unknown[0]}", f"is no {what} of this sweep (allowed: {', '.join(names)})")


def _drawable(refuse: Refuse, where: str, values: dict[str, Any]) -> None:
    for key, value in values.items():
        numbers = value if isinstance(value, (list, tuple)) else [value]
        if any(v is not None and abs(v) > MAX_MAGNITUDE for v in numbers):
            refuse(f"{where}.{key}", f"= {value} lies beyond ±{MAX_MAGNITUDE:g}, where no measure is")


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows")


def _number(value: float | None) -> str:
    if value is None:
        return "-"
    return f"{value:.0f}" if abs(value) >= 100 else f"{value:.3g}"


def _spread(s: dict[str, Any]) -> str:
    if not s["n"]:
        return "-"
    low, high = s["ci95"]
    return f"{_number(s['mean'])} [{_number(low)}, {_number(high)}] ({_number(s['min'])}-{_number(s['max'])})"


def _title(doc: dict[str, Any]) -> str:
    seeds = doc["seeds"]
    # Compared pairwise, not with a range: a hand-edited 0 and 10**12 must not build a list.
    steps = all(b - a == 1 for a, b in zip(seeds, seeds[1:]))
    shown = f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 1 and steps else ",".join(map(str, seeds))
    return f"sweep: seeds {shown}, {len(doc['runs'])} runs"


CAPTION = "mean [95 % bootstrap CI of the mean] (min-max); targets: runs meeting them"


def _rows(doc: dict[str, Any]) -> list[tuple[list[str], bool]]:
    """The report's rows, each its cells and whether a section ends after it."""
    aggregates = [doc["aggregate"][c["label"]] for c in doc["configs"]]
    rows = [(["runs finished / failed", *[f"{a['finished']} / {a['failed']}" for a in aggregates]], False)]
    for name in MEASURES:
        rows.append(([name, *[_spread(a["measures"][name]) for a in aggregates]],
                     name == EVALUATION[-1] or name == LEARNING[-1]))
    for target in TARGETS:  # their own order: sweep.json's keys are sorted
        name = target.measure
        rows.append(([f"{target.source}: {name} {target.text}",
                      *[f"{a['targets'][name]['met']} of {a['targets'][name]['of']}" for a in aggregates]], False))
    return rows


def table(doc: dict[str, Any]) -> Table:
    """Measures by config: mean [95 % CI of the mean] (min-max); then each target's share."""
    result = Table(title=_title(doc), caption=CAPTION)
    result.add_column("measure")
    for c in doc["configs"]:
        # Text, not markup: a config's path or its stem may hold brackets, as in [bold].
        result.add_column(Text(f"{c['label']}\n{c['config']}"), justify="right")
    for (name, *cells), end_section in _rows(doc):
        result.add_row(name, *[Text(cell) for cell in cells], end_section=end_section)
    return result


def markdown(doc: dict[str, Any], targets_only: bool = False) -> str:
    """The report's table as a Markdown table (for a README), its title and caption in a line
    after it; the configs are named as the sweep was given them (a path, or "defaults").
    `targets_only`: the runs' row and the targets' rows, not the measures'."""
    def line(cells: Sequence[str]) -> str:
        # A config's path may hold a backslash, a bar or a line break: none may end its cell.
        return "| " + " | ".join(cell.replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")
                                 for cell in cells) + " |"

    names = [c["config"] for c in doc["configs"]]
    if len(set(names)) < len(names):  # two configs of one path (edited between sweeps): their labels
        names = [c["label"] for c in doc["configs"]]
    rows = _rows(doc)
    if targets_only:
        rows = rows[:1] + rows[1 + len(MEASURES):]
    lines = [line(["measure", *names]), line(["---", *["---:"] * len(names)])]
    lines += [line(cells) for cells, _ in rows]
    return "\n".join(lines) + f"\n\n{_title(doc)}; {CAPTION}.\n"


def picture(doc: dict[str, Any], out: Path) -> Path:
    """Each evaluation measure's runs, config beside config: a box, every run as a dot, and
    the mean with its 95 % interval beside them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = [c["label"] for c in doc["configs"]]
    fig, axes = plt.subplots(2, 3, figsize=(4 * 3, 3.4 * 2), squeeze=False)
    rng = np.random.default_rng(0)  # the dots' sideways jitter only, the same on every redraw
    for ax, name in zip(axes.flat, EVALUATION):
        columns = [[r["measures"][name] for r in doc["runs"] if r["config"] == label and r["measures"]
                    and r["measures"][name] is not None] for label in labels]
        positions = range(1, len(labels) + 1)
        if any(columns):
            ax.boxplot([c or [np.nan] for c in columns], positions=list(positions), widths=0.5, showfliers=False)
        for x, column, label in zip(positions, columns, labels):
            ax.scatter(x + rng.uniform(-0.12, 0.12, len(column)), column, s=10, alpha=0.6, color="tab:blue")
            spread = doc["aggregate"][label]["measures"][name]
            if spread["n"]:
                mean, (low, high) = spread["mean"], spread["ci95"]
                # The bootstrap's means are summed in another order than the mean itself, so
                # with equal values an end of the interval can lie an ulp inside the mean.
                ax.errorbar(x + 0.35, mean, yerr=[[max(mean - low, 0.0)], [max(high - mean, 0.0)]], fmt="o",
                            color="tab:red", markersize=4, capsize=3)
        # A $ in a label (a file's stem) would start matplotlib's mathtext.
        ax.set_xticks(list(positions), [label.replace("$", r"\$") for label in labels], rotation=15, fontsize=7)
        ax.set_title(name, fontsize=9)
    fig.suptitle(f"sweep: {len(doc['runs'])} runs")
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    path = out / PICTURE
    atomic_write_bytes(path, buffer.getvalue())
    return path

