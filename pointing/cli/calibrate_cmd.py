"""`pointing calibrate`: the wizard on a backend, and `--check` of an existing file.

The file is written once, at the end, atomically, with the previous one kept beside it:
stopping, Ctrl-C or a device fault at any step leaves what was on disk as it was.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console
from rich.table import Table

from calibration import calfile, kept_answers
from calibration.check import check
from calibration.context import Context
from calibration.schema import Calibration
from calibration.summary import NAMES
from calibration.ui import Answers, AutoAnswers, TerminalAnswers
from calibration.wizard import OWNER, STEP_NAMES, StepFailed, Stopped, calibrate, parse_steps
from hal.config_schema import ConfigError
from hal.registry import BACKENDS, Robot
from pointing import signals
from pointing.run.runner import open_backend, start_devices
from pointing.setup.calibrated import defaults, with_zero
from pointing.setup.config import Config, load

console = Console()


def main(args: argparse.Namespace) -> int:
    if args.auto and args.backend is not None:
        _refuse_auto(args.backend)  # a flag's mistake first, before the config is asked for more
    config = load(args.config, {"backend": args.backend})
    try:
        steps = parse_steps(args.steps)
    except ValueError as exc:
        raise ConfigError("--steps", args.steps, str(exc)) from None
    if args.check is not None:
        return _check(config, args.check, args.rehash)
    if args.rehash:
        raise ConfigError("--rehash", "", "only with --check FILE")
    previous = _previous(args.out)
    robot = _open(with_zero(config, previous, str(args.out)), args.auto)
    answers: Answers = AutoAnswers(console) if args.auto else TerminalAnswers(console)
    ctx: Context | None = None
    try:
        if previous is not None and previous.devices != robot.identity():
            answers.say(f"[yellow]{args.out} was made with other devices; starting afresh (it will be kept)[/yellow]")
            previous = None
        ctx = Context(robot, defaults(config), answers, _previews(args.out), previous, out=str(args.out))
        answers.say(f"previews go to {ctx.previews}/")
        if not args.auto:
            _offer_kept(ctx, args.out)
        calibration = calibrate(ctx, steps)
    except (Stopped, StepFailed) as exc:
        console.print(f"[red]stopped: {exc}[/red]; {args.out} untouched{_kept_note(ctx, args.out)}")
        return 1
    except KeyboardInterrupt as stop:
        console.print(f"\n[red]stopped by {signals.named(stop)}[/red]; {args.out} untouched{_kept_note(ctx, args.out)}")
        return signals.exit_code(stop)
    except EOFError:
        # The answers ended (stdin from a file that ran out, a closed terminal): a user error,
        # with what was measured kept as at Ctrl-C.
        raise ConfigError("standard input", "", f"closed before the wizard finished; {args.out} "
                          f"untouched{_kept_note(ctx, args.out)}") from None
    except BaseException:
        console.print(f"[red]the session ended on an error[/red]; {args.out} untouched{_kept_note(ctx, args.out)}")
        raise
    finally:
        robot.close()
    kept = calfile.write(args.out, calibration)
    kept_answers.discard(args.out)
    sha = calfile.content_hash(calibration)
    kept_note = f"; the previous file is now {kept}" if kept else ""
    console.print(f"wrote {args.out} (sha256 {sha[:12]}…){kept_note}")
    console.print(f"use it: pointing run --backend {config.backend} --calibration {args.out}")
    return 0


def _offer_kept(ctx: Context, out: Path) -> None:
    """Answers an earlier session kept when it stopped: offered back, never taken silently."""
    found, note = kept_answers.load(out, ctx.robot.identity())
    if note:
        ctx.answers.say(f"[yellow]{note}[/yellow]")
    if not found:
        return
    names = ", ".join(NAMES.get(n, n) for n in found)
    if ctx.answers.confirm(f"{kept_answers.path_for(out)} holds answers of a session that stopped ({names}); "
                           "use them?", default=True):
        ctx.draft.update(found)


def _kept_note(ctx: Context | None, out: Path) -> str:
    """Keep what this session measured, and say how to go on from it."""
    if ctx is None or not ctx.draft:
        return ""
    path = kept_answers.save(out, ctx.robot.identity(), ctx.draft)
    done = sorted({OWNER[name].name for name in ctx.draft})
    left = [name for name in STEP_NAMES if name not in done]
    return (f"; the answers so far ({', '.join(done)}) are kept in {path}: `pointing calibrate --out {out} "
            f"--steps {','.join(left) or ','.join(done)}` goes on from them")


def _previous(out: Path) -> Calibration | None:
    """The calibration `--out` already holds, if any. Raises ConfigError when `out` is not a
    place a file can be written (a directory, a FIFO, a device): refused before any step is
    asked, so no answer is lost to a path that could never take them."""
    if out.is_dir() or (out.exists() and not out.is_file()):
        kind = "a directory" if out.is_dir() else "not a regular file"
        raise ConfigError("--out", str(out),
                          f"is {kind}; give the path of a calibration file (e.g. {out}/calibration.toml)")
    if not out.exists():
        return None
    try:
        return calfile.read(out)
    except ConfigError as exc:
        console.print(f"[yellow]{exc}; starting afresh (the file will be kept beside the new one)[/yellow]")
        return None


def _open(config: Config, auto: bool, *, checking: bool = False) -> Robot:
    if auto:
        _refuse_auto(config.backend)
    robot = open_backend(config)
    try:
        if checking:
            start_devices(robot)
        else:  # each step activates the arm when it needs it: the zero step must not (calibration.wizard)
            robot.arm.configure()
            robot.camera.configure()
    except BaseException:
        robot.close()
        raise
    return robot


def _refuse_auto(name: str) -> None:
    auto_backends = [d.name for d in BACKENDS.values() if d.simulated]  # a simulated world places its own object
    if name not in auto_backends:
        raise ConfigError("--auto", name, "a real arm needs a person to place the object and watch it; "
                          f"run the wizard without --auto (--auto works on {', '.join(auto_backends)})")


def _previews(out: Path) -> Path:
    return out.with_name(f"{out.stem}-preview")


def _check(config: Config, path: Path, rehash: bool) -> int:
    calibration = calfile.read(path, check_hash=not rehash)
    robot = _open(with_zero(config, calibration, str(path)), auto=False, checking=True)
    try:
        ctx = Context(robot, defaults(config), AutoAnswers(Console(quiet=True)), _previews(path), calibration)
        findings = check(ctx, calibration)
    finally:
        robot.close()
    table = Table(title=f"{path} against the connected {config.backend} setup", title_justify="left")
    for column in ("item", "recorded", "now", ""):
        table.add_column(column)
    for f in findings:
        table.add_row(f.item, f.recorded, f.now, "[green]ok[/green]" if f.ok else "[red]drifted[/red]")
    console.print(table)
    drifted = [f.item for f in findings if not f.ok]
    if drifted:
        console.print(f"[red]{len(drifted)} drifted[/red]: {', '.join(drifted)}; re-run those steps "
                      f"(pointing calibrate --out {path} --steps ...)")
        return 1
    if rehash:
        kept = calfile.write(path, calibration)
        console.print(f"sealed {path} again; the edited file is kept as {kept}")
    console.print("everything still holds")
    return 0
