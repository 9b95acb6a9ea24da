"""`pointing sweep`: plan the runs, hand them to an engine, keep sweep.json current, report."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from hal.config_schema import ConfigError
from pointing import signals
from pointing.run.directory import RunDirectory
from pointing.sweep import report
from pointing.sweep import task as one
from pointing.sweep.engines import engine
from pointing.sweep.plan import SweptConfig, parse_seeds, swept_configs, tasks

# Progress and failures go to stderr; the table, what a script may keep, to stdout.
console = Console(stderr=True)
out = Console()
log = logging.getLogger("pointing.sweep")


def main(args: argparse.Namespace) -> int:
    if args.report is not None:
        _check_alone(args)
        doc = report.read(args.report)
        out.print(report.table(doc))
        out.print(f"sweep: {args.report / report.FILE}   picture: {report.picture(doc, args.report)}")
        return 0
    _check_flags(args)
    seeds = parse_seeds(args.seeds)
    RunDirectory.check_new(args.out, "--out")
    configs = swept_configs(args.config)
    planned = tasks(configs, seeds, args.out)
    before = {t: one.earlier(t) for t in planned}
    runs = [r for r in before.values() if r is not None]
    pending = [t for t, r in before.items() if r is None]
    try:
        with engine(args.engine, args.jobs, args.scheduler) as runner:
            _make(runner.results(pending), runner.slots, len(planned), runs, configs, seeds, args.out)
    except KeyboardInterrupt as stop:
        report.write(args.out, report.document(configs, seeds, runs))
        console.print(f"pointing: stopped by {signals.named(stop)}; the runs under way checkpointed; the same "
                      "command continues the sweep", soft_wrap=True)
        return signals.exit_code(stop)
    doc = report.document(configs, seeds, runs)
    path = report.write(args.out, doc)
    out.print(report.table(doc))
    out.print(f"sweep: {path}   picture: {report.picture(doc, args.out)}")
    failed = [r for r in runs if r["status"] == "failed"]
    if failed:
        console.print(f"pointing: {len(failed)} of {len(runs)} runs failed (listed above, and in {path}); "
                      "the same command tries them again", soft_wrap=True, markup=False, highlight=False)
    return 1 if failed else 0


def _make(results: Any, slots: int, total: int, runs: list[dict[str, Any]], configs: list[SweptConfig],
          seeds: list[int], out_dir: Path) -> None:
    """Collect the records as runs end, saying each failure at once and keeping sweep.json
    current, so a sweep stopped in the middle still has what it made."""
    skipped = len(runs)
    with _progress() as progress:
        bar = progress.add_task("sweep", total=total, completed=skipped, running=0, failed=0)

        def show() -> None:
            failed = sum(r["status"] == "failed" for r in runs)
            progress.update(bar, completed=len(runs), running=min(slots, total - len(runs)), failed=failed)

        show()
        for result in runs:
            if result["status"] == "failed":
                _say_failed(progress.console, result)
        for result in results:
            runs.append(result)
            show()
            where = f"{result['config']} seed {result['seed']}"
            if result["status"] == "failed":
                _say_failed(progress.console, result)
            elif not console.is_terminal:
                log.info("%s: %s (%d of %d)", where, result["status"], len(runs), total)
            report.write(out_dir, report.document(configs, seeds, runs))


def _say_failed(to: Console, result: dict[str, Any]) -> None:
    # soft_wrap: one line a script can grep, with paths unbroken
    to.print(f"pointing: failed: {result['config']} seed {result['seed']}: {result['error']} (log: {result['log']})",
             soft_wrap=True, markup=False, highlight=False)


def _progress() -> Progress:
    return Progress(
        TextColumn("[bold]sweep"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} done · {task.fields[running]} running · "
                   "{task.fields[failed]} failed"),
        TimeElapsedColumn(),
        console=console,
        disable=not console.is_terminal,
    )


def _check_alone(args: argparse.Namespace) -> None:
    given = [flag for flag, value in (("--seeds", args.seeds), ("--config", args.config), ("--jobs", args.jobs),
                                      ("--scheduler", args.scheduler), ("--out", args.out)) if value is not None]
    if given or args.engine != "local":
        raise ConfigError("--report", str(args.report), f"stands alone (it redraws DIR/{report.FILE}); "
                                                        f"leave out {', '.join(given) or '--engine'}")


def _check_flags(args: argparse.Namespace) -> None:
    if args.seeds is None:
        raise ConfigError("--seeds", "", "is needed, e.g. --seeds 0-31 (or --report DIR alone, to redraw a sweep)")
    if args.out is None:
        raise ConfigError("--out", "", "is needed: the folder the sweep's runs and sweep.json go to")
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError("--jobs", str(args.jobs), "must be at least 1")
    if args.scheduler is not None and args.engine != "dask":
        raise ConfigError("--scheduler", args.scheduler, "only with --engine dask")
    if args.scheduler is not None and args.jobs is not None:
        raise ConfigError("--jobs", str(args.jobs), "the scheduler's workers decide how many runs go at once; "
                                                    "leave --jobs out with --scheduler")

