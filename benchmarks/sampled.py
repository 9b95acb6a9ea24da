"""Where the default run's time goes, sampled from outside: nothing in the run is wrapped.

A script, not a test. py-spy (the `[bench]` extra) samples this process; this script makes
the work to sample and reads what py-spy wrote:

    .venv/bin/py-spy record -r 500 -f raw -o /tmp/learn.txt -- .venv/bin/python benchmarks/sampled.py learn
    .venv/bin/py-spy record -r 500 -f raw -o /tmp/eval.txt -- .venv/bin/python benchmarks/sampled.py evaluate RUN_DIR
    .venv/bin/python benchmarks/sampled.py read /tmp/learn.txt [--top 25]

* `learn`: the default run's learning, recording on, as `pointing run` makes it minus the
  evaluation and the figures (`Runner(config, directory, evaluate=None).start()` in a
  temporary folder).
* `evaluate RUN_DIR`: the evaluation's two tests on a finished run's map, one after the
  other in this process (in a run each has a process of its own), with the run's config.
* `read FILE`: py-spy's raw output (one line per distinct stack, then its count of samples)
  as two tables over the samples of this script's main thread: the share each function was
  running itself (a C function such as `stepSimulation` shows as the Python line that
  called it), and the share it was on the stack at all.

bench_run.py times the same learning with wrappers (a microsecond a call, and a call
counted for every part); this shows what it cannot: a share for every function at once.
"""

from __future__ import annotations

import argparse
import collections
import tempfile
from pathlib import Path

from rich.console import Console
from rich.table import Table

# Imported here, not in `_sampled`: the samples are of the work, not of loading it.
from pointing.learner.sensorimotor import SensorimotorMap
from pointing.run import checkpoint as ckpt
from pointing.run.directory import RunDirectory
from pointing.run.evaluation import TESTS, TestJob, run_test, targets_of
from pointing.run.runner import Runner
from pointing.setup.config import accepted_hashes, evaluation_method, load

ENTRY = "_sampled"  # the function every sampled stack of the work passes through


def _sampled(what: str, run_dir: Path | None) -> None:
    if what == "learn":
        with tempfile.TemporaryDirectory(prefix="sampled-") as folder:
            Runner(load(None), RunDirectory(Path(folder) / "run"), evaluate=None).start()
        return
    assert run_dir is not None
    directory = RunDirectory(run_dir)
    config = directory.load_config()
    loaded = ckpt.read(directory.checkpoint, accepted_hashes(config))
    sensorimotor = SensorimotorMap.from_arrays(loaded.map_arrays, str(directory.checkpoint))
    method = evaluation_method(config)
    for test, targets in zip(TESTS, targets_of(config, method)):
        run_test(config, sensorimotor, TestJob(test, targets, config.evaluation.seed, method))


def _function(frame: str) -> str:
    """`name (path/file.py:line)` -> `name (file.py)`: one row per function, not per line."""
    name, _, where = frame.partition(" (")
    return f"{name} ({where.rsplit('/', 1)[-1].split(':')[0]})" if where else name


def read(path: Path, top: int) -> None:
    own: collections.Counter[str] = collections.Counter()
    on_stack: collections.Counter[str] = collections.Counter()
    total = 0
    for line in path.read_text(encoding="utf-8").splitlines():
        stack, _, count = line.rpartition(" ")
        frames = stack.split(";")
        names = [_function(f) for f in frames]
        entry = next((i for i, n in enumerate(names) if n.startswith(ENTRY + " ")), None)
        if entry is None:
            continue  # another thread's (the recording's frames, the watchdog) or start-up
        samples = int(count)
        total += samples
        own[f"{names[-1]} line {frames[-1].rsplit(':', 1)[-1].rstrip(')')}"] += samples
        for name in set(names[entry + 1:]):
            on_stack[name] += samples
    console = Console()
    console.print(f"{path}: {total} samples of the main thread's work")
    for title, counts in (("running itself (by line)", own), ("on the stack", on_stack)):
        table = Table(title=title)
        table.add_column("share", justify="right")
        table.add_column("function")
        for name, samples in counts.most_common(top):
            table.add_row(f"{100 * samples / max(total, 1):.1f} %", name)
        console.print(table)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("learn", help="the default run's learning, for py-spy to sample")
    evaluate = sub.add_parser("evaluate", help="a finished run's evaluation, for py-spy to sample")
    evaluate.add_argument("run_dir", type=Path)
    reader = sub.add_parser("read", help="py-spy's raw output as tables")
    reader.add_argument("file", type=Path)
    reader.add_argument("--top", type=int, default=25)
    args = parser.parse_args()
    if args.what == "read":
        read(args.file, args.top)
    else:
        _sampled(args.what, getattr(args, "run_dir", None))


if __name__ == "__main__":
    main()
