"""`pointing sweep`: plan the runs, hand them to an engine, keep sweep.json current, report."""

from __future__ import annotations

import argparse
import logging
import os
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
from pointing.sweep.plan import STOP, SweptConfig, fix, parse_seeds, swept_configs, tasks
from pointing.sweep.stop import Stop

# Progress and failures go to stderr; the table, what a script may keep, to stdout.
console = Console(stderr=True)
out = Console()
log = logging.getLogger("pointing.sweep")


def main(args: argparse.Namespace) -> int:
    """`pointing sweep`: 0 when every run finished, 1 when some failed (one line each, and
    one at the end), 128 + the signal's number when SIGINT, SIGTERM or SIGHUP stopped it.

    A stop starts no further run, passes the signal to each run under way (it checkpoints
    and ends, and the same command resumes it), waits for them and keeps in sweep.json every
    run that finished; a second signal while they stop changes nothing. `--jobs` lies in
    [1, the machine's cores (os.cpu_count())]: more runs at once than cores only slow each
    other down, so more is refused, not clamped. The sweep holds a lock on `--out` for its
    life, so a second sweep there is refused, naming the holder.

    Raises ConfigError (exit 2) for a flag, config or sweep.json that cannot be used, or an
    `--out` another sweep holds; OSError when `--out` cannot be written."""
    if args.report is not None:
        _check_alone(args)
        doc = report.read(args.report)
        picture = report.picture(doc, args.report)
        if args.markdown:
            print(report.markdown(doc, targets_only=args.markdown == "targets"), end="")
            return 0
        out.print(report.table(doc))
        out.print(f"sweep: {args.report / report.FILE}   picture: {picture}")
        return 0
    _check_flags(args)
    seeds = parse_seeds(args.seeds)
    RunDirectory.check_new(args.out, "--out")
    configs = swept_configs(args.config, args.overlay)
    args.out.mkdir(parents=True, exist_ok=True)
    # RunDirectory's lock: the same OS lock on the folder, the same one line naming its holder.
    holder = RunDirectory(args.out)
    holder.acquire("--out")
    try:
        return _sweep(args, configs, seeds)
    finally:
        one.clear_stop(args.out / STOP)
        holder.release()


def _sweep(args: argparse.Namespace, configs: list[SweptConfig], seeds: list[int]) -> int:
    one.clear_stop(args.out / STOP)
    fix(configs, args.out)
    planned = tasks(configs, seeds, args.out)
    # A signal before the runs start raises as anywhere: nothing is under way, nothing written.
    before = {t: one.earlier(t) for t in planned}
    runs = [r for r in before.values() if r is not None]
    pending = [t for t, r in before.items() if r is None]
    with Stop() as stop:  # from here until sweep.json is written a signal is noted, acted on where the runs allow
        with engine(args.engine, args.jobs, args.scheduler) as runner:
            _make(runner.results(pending, stop), runner.slots, len(planned), runs, configs, seeds, args.out, stop)
        doc = report.document(configs, seeds, runs)
        path = report.write(args.out, doc)
    stopped = stop.interrupt()
    if stopped is not None:
        console.print(f"pointing: stopped by {signals.named(stopped)}; the runs under way checkpointed; the same "
                      "command continues the sweep", soft_wrap=True, markup=False, highlight=False)
        return signals.exit_code(stopped)
    out.print(report.table(doc))
    out.print(f"sweep: {path}   picture: {report.picture(doc, args.out)}")
    failed = [r for r in runs if r["status"] == "failed"]
    if failed:
        console.print(f"pointing: {len(failed)} of {len(runs)} runs failed (listed above, and in {path}); "
                      "the same command tries them again", soft_wrap=True, markup=False, highlight=False)
    return 1 if failed else 0


def _make(results: Any, slots: int, total: int, runs: list[dict[str, Any]], configs: list[SweptConfig],
          seeds: list[int], out_dir: Path, stop: Stop) -> None:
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
            if stop.signum is not None and result["status"] == "failed":
                # Most likely the stop's own doing (a run told to stop ends unfinished), and
                # not a failure to list: the same command continues the run, or tries it again.
                continue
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
    given = [flag for flag, value in (("--seeds", args.seeds), ("--config", args.config), ("--with", args.overlay),
                                      ("--jobs", args.jobs), ("--scheduler", args.scheduler), ("--out", args.out))
             if value is not None]
    if given or args.engine != "local":
        raise ConfigError("--report", str(args.report), f"stands alone (it redraws DIR/{report.FILE}); "
                                                        f"leave out {', '.join(given) or '--engine'}")


def _check_flags(args: argparse.Namespace) -> None:
    if args.markdown:
        raise ConfigError("--markdown", "", "only with --report DIR (it prints that sweep's table as Markdown)")
    if args.seeds is None:
        raise ConfigError("--seeds", "", "is needed, e.g. --seeds 0-31 (or --report DIR alone, to redraw a sweep)")
    if args.out is None:
        raise ConfigError("--out", "", "is needed: the folder the sweep's runs and sweep.json go to")
    cores = os.cpu_count() or 1
    if args.jobs is not None and not 1 <= args.jobs <= cores:
        raise ConfigError("--jobs", str(args.jobs), f"must lie in [1, {cores}]: at most one run per core of this "
                                                    "machine (more at once only slow each other down)")
    if args.scheduler is not None and args.engine != "dask":
        raise ConfigError("--scheduler", args.scheduler, "only with --engine dask")
    if args.scheduler is not None and args.jobs is not None:
        raise ConfigError("--jobs", str(args.jobs), "the scheduler's workers decide how many runs go at once; "
                                                    "leave --jobs out with --scheduler")

