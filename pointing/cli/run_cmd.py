"""`pointing run`, `pointing evaluate` and `pointing plots`: the experiment as a user runs it."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from hal.config_schema import ConfigError
from pointing.learner.sensorimotor import SensorimotorMap
from pointing.run import checkpoint as ckpt
from pointing.run import paper_check
from pointing.run.directory import RunDirectory
from pointing.run.evaluation import Evaluation, evaluate
from pointing.run.experiment import Experiment, Learner
from pointing.run.runner import Runner, Stopped, default_out
from pointing.setup.calibrated import CalibrationUse, apply, load_use
from pointing.setup.config import Config, config_hash, derive, has_person, load

# Progress and notes go to stderr; the summary, what a script may want to keep, to stdout.
console = Console(stderr=True)
out = Console()
log = logging.getLogger("pointing.run")


def _progress(person: bool) -> Progress:
    """The bar on stderr; none where the terminal is the person's (their prompts say where the run is)."""
    return Progress(
        TextColumn("[bold]{task.fields[stage]:<16}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("episodes · iter {task.fields[iteration]} · neurons {task.fields[neurons]} · "
                   "G {task.fields[G]:.3f}"),
        TimeElapsedColumn(),
        console=console,
        disable=person or not console.is_terminal,
    )


def _evaluator(progress: Progress, evaluation: Evaluation) -> Any:
    def run(config: Config, learner: Learner) -> dict[str, Any]:
        reach, point = evaluation.reach_targets, evaluation.point_targets
        log.info("evaluating on %d fresh reachable and %d out-of-reach targets (%s)", reach, point, evaluation.method)
        task = progress.add_task("evaluate", total=reach + point, stage="evaluation",
                                 iteration="-", neurons=learner.sensorimotor.n_units, G=0.0)
        return evaluation.run(learner.sensorimotor, on_target=lambda: progress.advance(task))
    return run


def run(args: argparse.Namespace) -> int:
    overrides = {"backend": args.backend, "seed": args.seed}
    if args.resume is not None:
        directory = RunDirectory(args.resume)
        config = directory.load_config()
        own = directory.calibration()
        use = None if own is None else load_use(own, args.accept_calibration)
        if args.calibration is not None and (use is None or load_use(args.calibration, True).sha256 != use.sha256):
            raise ConfigError(str(args.calibration), "--calibration",
                              "is not the calibration this run started with; resume without it")
        if args.config is not None or any(v is not None for v in overrides.values()) or _flagged(args):
            asked = (load(args.config, overrides) if args.config is not None
                     else load(directory.file(RunDirectory.CONFIG), overrides, recorded=True))
            asked = _with_flags(asked, args)
            if args.config is not None and use is not None:
                asked = apply(asked, use.calibration, str(use.source))
            if config_hash(asked) != config_hash(config):
                raise ConfigError(str(args.resume), "--resume",
                                  "the options given differ from the run's own config.toml; resume without them")
    else:
        config = _with_flags(load(args.config, overrides), args)
        use = None
        if args.calibration is not None:
            use = load_use(args.calibration, args.accept_calibration)
            config = apply(config, use.calibration, str(args.calibration))
        if args.out is not None:
            RunDirectory.check_new(args.out)
        directory = RunDirectory(args.out or default_out(config))
    with _progress(has_person(config)) as progress, Evaluation(
            config, seed=config.evaluation.seed, workspace=workspace_fit(use)) as evaluation:
        task = progress.add_task("run", total=config.learner.episodes, stage="starting", iteration=0,
                                 neurons=0, G=1.0)

        last: list[tuple[str, int]] = []

        def on_tick(experiment: Experiment) -> None:
            evaluation.start()  # the devices are up and learning runs: the evaluation's processes start beside it
            s = experiment.state
            progress.update(task, completed=s.episode, stage=s.stage, iteration=s.iteration,
                            neurons=experiment.learner.sensorimotor.n_units, G=experiment.learner.habituation.G)
            if not console.is_terminal and (not last or last[-1] != (s.stage, s.episode)):
                # No bar without a terminal (a log file, CI, a pipe): a plain line per change.
                last[:] = [(s.stage, s.episode)]
                log.info("stage %s, episode %d of %d, iteration %d, neurons %d, G %.3f", s.stage, s.episode,
                         config.learner.episodes, s.iteration, experiment.learner.sensorimotor.n_units,
                         experiment.learner.habituation.G)

        runner = Runner(config, directory, calibration=use, on_tick=on_tick, evaluate=_evaluator(progress, evaluation),
                        live_port=args.live_port if args.live else None)
        runner.on_recording = _announce
        # The figures need only what was learned: drawn on a thread of their own while the
        # evaluation runs (in processes of its own, or one test shorter than the other).
        drawing = ThreadPoolExecutor(max_workers=1, thread_name_prefix="figures")
        drawn: list[Future[list[Path]]] = []
        if config.record.figures:
            runner.on_learned = lambda learned: drawn.append(drawing.submit(_draw, learned, directory.figures))
        try:
            outcome = runner.resume() if args.resume is not None else runner.start()
        except Stopped as stopped:
            progress.stop()
            print(f"pointing: {stopped}", file=sys.stderr)
            return stopped.exit_code
        finally:
            drawing.shutdown(wait=True)
    if outcome.already_finished:
        console.print(f"{directory.path}: this run already finished; nothing to resume "
                      f"(metrics in {directory.file(RunDirectory.METRICS)})")
        _complete_figures(config, directory, outcome.metrics)
        return 0
    for future in drawn:
        future.result()  # a figure that failed to draw fails the command, as it always did
    _summary(outcome.metrics, directory, figures=config.record.figures)
    return 0


def _complete_figures(config: Config, directory: RunDirectory, metrics: dict[str, Any]) -> None:
    """A finished run owes its figures too: those a stop left undrawn are drawn now."""
    if not config.record.figures:
        return
    from pointing.run import figures

    left = figures.missing(directory.figures)
    if left:
        _draw(metrics, directory.figures)
        console.print(f"drew the figures a stop had left undrawn ({', '.join(left)}) in {directory.figures}",
                      soft_wrap=True, markup=False, highlight=False)


def _draw(metrics: dict[str, Any], where: Path) -> list[Path]:
    from pointing.run import figures  # matplotlib: loaded when the figures are drawn, not at start-up

    return figures.draw_all(metrics, where)


def _announce(recorder: Any) -> None:
    """Where the session is going, once its recording is open (a test waits for the live line)."""
    if recorder.path is not None:
        log.info("recording to %s", recorder.path)
    if recorder.live_port is not None:
        print(f"pointing: live on ws://127.0.0.1:{recorder.live_port} (Foxglove: Open connection, "
              "Foxglove WebSocket)", file=sys.stderr, flush=True)


def _flagged(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    """The config changes `run`'s own flags ask for, by table (the config's names)."""
    changes: dict[str, dict[str, Any]] = {}
    if args.episodes:
        changes["learner"] = {"episodes": args.episodes}
    if args.demonstrator:
        changes["demonstrator"] = {"kind": args.demonstrator}
    return changes


def _with_flags(config: Config, args: argparse.Namespace) -> Config:
    """`config` with `run`'s flags laid over it; a refusal names the flags."""
    changes = _flagged(args)
    if not changes:
        return config
    flags = ", ".join(f for f, table in (("--episodes", "learner"), ("--demonstrator", "demonstrator"))
                      if table in changes)
    return derive(config, changes, flags)


def workspace_fit(use: CalibrationUse | None) -> tuple[tuple[float, float, float], ...] | None:
    """The calibration's workspace fit (arm plane -> image), which the camera evaluation reads
    the object's position through; None without a calibration or a workspace step."""
    if use is None or use.calibration.workspace is None:
        return None
    return use.calibration.workspace.plane_to_image


def _summary(m: dict[str, Any], directory: RunDirectory, *, figures: bool) -> None:
    table = Table(title=f"run {directory.path}  ({m['backend']}, seed {m['seed']}, {m['wall_time_s']:.0f} s)")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_column("paper / target")
    if m.get("calibration_hash"):
        # The run keeps its own copy of the file it was given: that copy is the one named.
        table.caption = f"calibration {directory.calibration()} (sha256 {m['calibration_hash'][:12]}…)"
    else:
        table.caption = "no calibration: the config's own values"
    attempts = m["pointing"]["attempts_per_episode"]
    paper = paper_check.summary(m)
    recovery = paper["error_recovery"]
    rows = [
        ("neurons at the end of reaching", m["mran"]["neurons_at_reaching_end"], "20 (20 ± 6)"),
        ("  share present by iteration 250", paper["share_of_reaching_neurons_by_250"], "≥ 0.6"),
        ("error at iteration 250 / first 50", paper["error_250_over_first_50"], "≤ 0.2"),
        ("reaching ended at iteration", m["mran"]["reaching_end_iteration"], "~600"),
        ("neurons added by 10 episodes", paper["neurons_added_by_10_episodes"], "7 (7 ± 4)"),
        ("neurons at the end", m["mran"]["neurons_final"], "27 (27 ± 7)"),
        ("error on pointing data: before → peak", f"{recovery['before']} → {recovery['peak']}", "jumps"),
        ("  iterations until back within 1.5x", recovery["recovered_after"], "≤ 300"),
        ("stage (b) saturated after stimuli", paper["stage_b_stimuli"], "16 (16 ± 2)"),
        ("episodes / interactions", f"{m['pointing']['episodes']} / {m['pointing']['interactions']}", ""),
        ("captures failed after an interaction", _capture_failures(m), "0"),
        ("attempts, first 5 episodes (mean)", _mean(attempts[:5]), "falls"),
        ("attempts, last 5 episodes (mean)", _mean(attempts[-5:]), "falls"),
        ("Q moves reached J2 >= 175 deg", _q(m), "≥ 80 % of episodes"),
    ]
    e = m.get("evaluation")
    if e:
        rows += [
            ("eval: reach error mean / p95 px", f"{e['reach_error_px']['mean']} / {e['reach_error_px']['p95']}",
             "≤ 5 mean"),
            ("eval: reach covered", e["reach_success_rate"], "≥ 0.95"),
            ("eval: pointing success", e["pointing_success_rate"], "≥ 0.90"),
            ("eval: pointing angle error mean deg", e["pointing_angle_error_deg"]["mean"], ""),
        ]
    # What went wrong on the backend's lines and was retried or survived, one row per line.
    lines: dict[str, dict[str, int]] = m.get("line_faults") or {}
    if not lines:
        rows.append(("line faults", "none (no line)", ""))
    for line, counts in lines.items():
        seen = ", ".join(f"{name.replace('_', ' ')} {value}" for name, value in counts.items()
                         if value and name != "requests")
        of = f" of {counts['requests']} requests" if "requests" in counts else ""
        rows.append((f"line faults ({line})", (seen or "none") + of, "lost, retried, faulted"))
    for name, value, target in rows:
        table.add_row(name, str(value), target)
    out.print(table)
    drawn = directory.figures if figures else f"not drawn ([record] figures = false; pointing plots {directory.path})"
    out.print(f"metrics: {directory.file(RunDirectory.METRICS)}   figures: {drawn}")


def _capture_failures(m: dict[str, Any]) -> str:
    p = m["pointing"]
    # metrics.json of a build before the count: the same count from what it does hold
    failed = p.get("capture_failures", p["interactions"] - sum(p["episode_success"]))
    return f"{failed} of {p['interactions']}"


def _q(m: dict[str, Any]) -> str:
    q = m["pointing"]["q_moves"]
    return f"{q['reached_straight_elbow']} of {q['episodes_with_q_moves']} episodes"


def _mean(values: list[int]) -> str:
    return f"{sum(values) / len(values):.1f}" if values else "-"


def evaluate_run(run_dir: Path, *, seed: int | None = None, reach_targets: int | None = None,
                 point_targets: int | None = None, method: str | None = None) -> dict[str, Any]:
    """A run's learned state on fresh targets (`pointing evaluate`, `pointing.evaluate`).

    Raises ConfigError for a directory without a readable checkpoint of this config."""
    directory = RunDirectory(run_dir)
    config = directory.load_config()
    loaded = ckpt.read(directory.checkpoint, config_hash(config))
    try:
        sensorimotor = SensorimotorMap.from_arrays(loaded.map_arrays, str(directory.checkpoint))
    except ValueError as exc:
        raise ConfigError(str(directory.checkpoint), "", f"checkpoint refused: {exc}") from None
    if not loaded.meta.get("state", {}).get("finished"):
        console.print(f"{directory.path}: the run has not finished; evaluating its last checkpoint")
    if method is not None:
        config = derive(config, {"evaluation": {"method": method}}, "--method")
    own = directory.calibration()
    return evaluate(
        config, sensorimotor,
        seed=config.evaluation.seed if seed is None else seed,
        reach_targets=reach_targets, point_targets=point_targets,
        workspace=workspace_fit(None if own is None else load_use(own, True)),
    )


def evaluate_cmd(args: argparse.Namespace) -> int:
    result = evaluate_run(args.run_dir, seed=args.seed, reach_targets=args.reach_targets,
                          point_targets=args.point_targets, method=args.method)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:>26}: {value}")
    return 0


def finished_metrics(directory: RunDirectory) -> dict[str, Any]:
    """A finished run's metrics.json; ConfigError (naming the file) when there is none."""
    metrics = directory.finished_metrics()
    if metrics is None:
        raise ConfigError(str(directory.file(RunDirectory.METRICS)), "", "missing or not JSON; has the run finished?")
    return metrics


def plots_cmd(args: argparse.Namespace) -> int:
    directory = RunDirectory(args.run_dir)
    metrics = finished_metrics(directory)
    for path in _draw(metrics, directory.figures):
        print(path)
    return 0
