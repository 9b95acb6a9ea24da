"""Run every benchmark and, if asked, rewrite the benchmark table of docs/benchmarks.md from what they measured.

    .venv/bin/python benchmarks/run_all.py [--quick] [--fuzz] [--write-docs] [--only NAME,...]

Each script runs in a subprocess of its own (a crash, a leaked thread or a PyBullet world
cannot touch the next one), with its human output on this terminal, and writes its
machine-readable result with `--json` (benchmarks/bench_result.py). Each result is stamped with
the commit it measured (`git rev-parse --short HEAD`, "+dirty" when the tree has changes)
and the date. `--write-docs` replaces the table between the page's markers
(benchmarks/page_table.py) atomically, and only after every benchmark succeeded, so the
table always comes from one run of all of them. `--quick` gives each benchmark a smaller
workload, to see that everything runs (its dates say "--quick": not numbers for the docs). The fuzz campaign
takes about 15 minutes at full size, so it runs only with `--fuzz`.
"""

from __future__ import annotations

import argparse
import datetime
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import bench_result
import page_table

from hal.files import atomic_write_text

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


@dataclass(frozen=True)
class Benchmark:
    name: str  # the script, benchmarks/<name>.py
    full: tuple[str, ...] = ()  # arguments for the docs' numbers (the script's defaults if empty)
    quick: tuple[str, ...] = ()  # arguments for a run that only shows everything works


BENCHMARKS = (
    Benchmark("bench_vision", quick=("--frames", "5", "--repeats", "5")),
    Benchmark("bench_sim", quick=("--moves", "30")),
    Benchmark("bench_mran", quick=("--calls", "600", "--rounds", "10")),
    Benchmark("bench_run", quick=("--episodes", "3")),
    Benchmark("bench_reach_baselines", quick=("--targets", "20")),
    Benchmark("bench_bus_cycle", quick=("--cycles", "100")),
    Benchmark("bench_record", full=("--rounds", "3"), quick=("--episodes", "3")),
)
FUZZ = Benchmark("fuzz_decoders", quick=("--n", "1000"))


@dataclass(frozen=True)
class Measured:
    result: bench_result.Result
    commit: str
    date: str
    seconds: float


def commit() -> str:
    """The short commit of HEAD, "+dirty" when tracked or untracked files differ from it."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, check=True, capture_output=True, text=True).stdout.strip()

    return git("rev-parse", "--short", "HEAD") + ("+dirty" if git("status", "--porcelain") else "")


def run(bench: Benchmark, quick: bool, out: Path) -> Measured | None:
    """One benchmark in its own process; None (and why, on stderr) when it gave no result."""
    path = out / f"{bench.name}.json"
    argv = [sys.executable, str(HERE / f"{bench.name}.py"), *(bench.quick if quick else bench.full),
            "--json", str(path)]
    print(f"\n=== {bench.name}: {' '.join(argv[2:])}", flush=True)
    t0 = time.perf_counter()
    code = subprocess.run(argv, cwd=ROOT).returncode
    seconds = time.perf_counter() - t0
    if code != 0 or not path.exists():
        print(f"=== {bench.name} FAILED (exit status {code}, {'no result' if not path.exists() else 'result kept'})",
              file=sys.stderr, flush=True)
        return None
    print(f"=== {bench.name}: {seconds:.0f} s", flush=True)
    date = datetime.datetime.now(datetime.UTC).date().isoformat()
    return Measured(bench_result.read(path), commit(), date + (" (--quick)" if quick else ""), seconds)


def table_rows(measured: list[Measured]) -> list[page_table.TableRow]:
    return [page_table.TableRow(m.result.benchmark, row.compared, row.baseline, row.measured, row.ratio,
                                  m.commit, m.date)
            for m in measured for row in m.result.rows]


def chosen(only: str, fuzz: bool) -> list[Benchmark]:
    every = [*BENCHMARKS, FUZZ]
    if not only:
        return [*BENCHMARKS, *([FUZZ] if fuzz else [])]
    names = [n.strip() for n in only.split(",") if n.strip()]
    unknown = sorted(set(names) - {b.name for b in every})
    if unknown:
        raise SystemExit(f"run_all.py: unknown benchmark(s) {unknown}; have {[b.name for b in every]}")
    return [b for b in every if b.name in names]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small workloads: see that everything runs")
    parser.add_argument("--fuzz", action="store_true", help="also the fuzz campaign (about 15 min at full size)")
    parser.add_argument("--only", default="", metavar="NAME,...", help="only these benchmarks (no --write-docs)")
    parser.add_argument("--write-docs", action="store_true", help="rewrite the benchmark table of docs/benchmarks.md")
    parser.add_argument("--page", type=Path, default=ROOT / "docs" / "benchmarks.md", help="the page to rewrite")
    args = parser.parse_args()
    if args.write_docs and args.only:
        parser.error("--write-docs rewrites the whole table, from every benchmark: leave out --only")
    page = args.page.read_text(encoding="utf-8") if args.write_docs else ""
    if args.write_docs:
        try:
            page_table.check(page)  # before minutes of benchmarks, not after
        except page_table.MarkersError as exc:
            parser.error(f"{args.page}: {exc}")

    benches = chosen(args.only, args.fuzz)
    with tempfile.TemporaryDirectory(prefix="run_all-") as tmp:
        measured = [m for b in benches if (m := run(b, args.quick, Path(tmp))) is not None]
    table = page_table.render(table_rows(measured))
    print(f"\n{table}\n")
    failed = [b.name for b in benches if b.name not in {m.result.benchmark for m in measured}]
    for m in measured:
        print(f"{m.result.benchmark}: {m.seconds:.0f} s")
    if failed:
        print(f"failed: {', '.join(failed)}; the page is left as it was", file=sys.stderr)
        return 1
    if args.write_docs:
        # Read again: the page may have been edited during the minutes the benchmarks took.
        atomic_write_text(args.page, page_table.rewrite(args.page.read_text(encoding="utf-8"), table))
        print(f"{args.page}: benchmark table rewritten ({len(table.splitlines()) - 2} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
