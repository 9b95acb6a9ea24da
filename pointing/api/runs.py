"""Run the experiment, evaluate and replay from Python, with typed results.

Thin over the commands: `run` and `sweep` parse their arguments with the `pointing` command's
own parser and call its handlers (the same code path, checks and files as `pointing run` and
`pointing sweep`); `evaluate` and `replay` call what `pointing evaluate` and `pointing replay`
call. What they return is read from the files the run wrote, as a script would.
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pointing.run.replay import Report
    from pointing.setup.config import Config


@dataclass(frozen=True)
class Stage:
    """One LCAS stage of a run (see the glossary): its name in files (`a_babbling`, ...), the
    MRAN iterations it spanned and the stimuli it took."""

    name: str
    start_iteration: int
    end_iteration: int | None
    stimuli: int


@dataclass(frozen=True)
class Evaluation:
    """The learned state tested on fresh targets, MRAN output only.

    Attributes:
        reach_error_px: mean distance between fingertip and object after a reach, px.
        reach_error_p95_px: its 95th percentile, px.
        reach_success_rate: share of reaches that covered the object, 0-1.
        pointing_success_rate: share of out-of-reach targets the first gesture points at, 0-1.
        pointing_angle_error_deg: mean angle at the eye between hand and object, degrees.
        n_reach: reachable targets tested.
        n_point: out-of-reach targets tested.
        method: `truth` (the simulator judges) or `camera`.
        raw: the whole JSON object, for keys not named here.
    """

    reach_error_px: float | None
    reach_error_p95_px: float | None
    reach_success_rate: float | None
    pointing_success_rate: float | None
    pointing_angle_error_deg: float | None
    n_reach: int
    n_point: int
    method: str
    raw: dict[str, Any]

    @classmethod
    def from_json(cls, e: dict[str, Any]) -> Evaluation:
        """From the `evaluation` object of `metrics.json` or `pointing evaluate --json`.

        Args:
            e: that object, parsed.
        """
        reach, angle = e.get("reach_error_px") or {}, e.get("pointing_angle_error_deg") or {}
        return cls(reach.get("mean"), reach.get("p95"), e.get("reach_success_rate"), e.get("pointing_success_rate"),
                   angle.get("mean"), int(e.get("n_reach") or 0), int(e.get("n_point") or 0),
                   str(e.get("method", "truth")), e)


@dataclass(frozen=True)
class Metrics:
    """A finished run's `metrics.json`, the keys scripts may rely on (docs: Reading the results).

    Attributes:
        backend: the backend it ran on.
        seed: its seed.
        wall_time_s: how long it took, s.
        config_hash: the hash of its resolved config.
        stages: the LCAS stages, in order.
        neurons_at_reaching_end: MRAN units when reaching saturated.
        neurons_final: MRAN units at the end.
        attempts_per_episode: attempts until the demonstrator reacted, per episode.
        capture_failures: interactions after which the object was not found at the hand.
        evaluation: the evaluation on fresh targets, None when the run has none.
        raw: the whole document.
    """

    backend: str
    seed: int
    wall_time_s: float
    config_hash: str
    stages: tuple[Stage, ...]
    neurons_at_reaching_end: int | None
    neurons_final: int
    attempts_per_episode: tuple[int, ...]
    capture_failures: int
    evaluation: Evaluation | None
    raw: dict[str, Any]

    @classmethod
    def from_json(cls, m: dict[str, Any]) -> Metrics:
        """From the parsed `metrics.json`.

        Args:
            m: the document.

        Raises:
            KeyError: a key scripts may rely on is missing (not a metrics.json).
        """
        p = m["pointing"]
        return cls(
            m["backend"], int(m["seed"]), float(m["wall_time_s"]), m["config_hash"],
            tuple(Stage(s["name"], s["start_iteration"], s.get("end_iteration"), s["stimuli"]) for s in m["stages"]),
            m["mran"].get("neurons_at_reaching_end"), int(m["mran"]["neurons_final"]),
            tuple(p["attempts_per_episode"]), int(p.get("capture_failures", 0)),
            Evaluation.from_json(m["evaluation"]) if m.get("evaluation") else None, m,
        )

    @classmethod
    def read(cls, run_dir: str | Path) -> Metrics:
        """A run directory's metrics.

        Args:
            run_dir: the run directory.

        Raises:
            hal.config_error.ConfigError: the run has not finished (no readable metrics.json).
        """
        from pointing.cli.run_cmd import finished_metrics
        from pointing.run.directory import RunDirectory

        return cls.from_json(finished_metrics(RunDirectory(Path(run_dir))))


@dataclass(frozen=True)
class RunResult:
    """A finished run: where it is and what it measured.

    Attributes:
        directory: the run directory (metrics.json, events.jsonl, checkpoint.npz,
            figures/, session.mcap).
        metrics: its `Metrics`.
    """

    directory: Path
    metrics: Metrics

    @property
    def figures(self) -> list[Path]:
        """The figures the run drew (empty with `[record] figures = false`)."""
        return sorted((self.directory / "figures").glob("*.png"))

    @property
    def session(self) -> Path:
        """The run's first recording, `session.mcap`."""
        return self.directory / "session.mcap"


class RunStopped(RuntimeError):
    """A run stopped before it finished (a signal, or the person left); it checkpointed,
    and `pointing.run(resume=DIR)` goes on from there. `exit_code` is the command's."""

    def __init__(self, directory: Path, exit_code: int) -> None:
        super().__init__(f"{directory}: the run stopped (exit {exit_code}); pointing.run(resume={str(directory)!r}) "
                         "continues it")
        self.directory, self.exit_code = directory, exit_code


def run(config: str | Path | Config | None = None, *, backend: str | None = None, seed: int | None = None,
        episodes: int | None = None, out: str | Path | None = None, resume: str | Path | None = None,
        calibration: str | Path | None = None, echo: bool = False, **overrides: Any) -> RunResult:
    """Run the whole experiment, as `pointing run` does, and return its metrics.

    Args:
        config: None (defaults), a path to a `pointing.toml`, or a `Config`.
        backend: a registered backend's name (default: the config's, `sim`).
        seed: seeds the world, the learner and the demonstrator (default: the config's, 0).
        episodes: pointing episodes (default: the config's, 30).
        out: the run directory, new or empty (default: `runs/<backend>-seed<N>-<time>`).
        resume: instead, continue the run in this directory from its last checkpoint.
        calibration: a `calibration.toml` from `pointing calibrate`.
        echo: print the summary table on stdout as the command does (default: quiet).
        **overrides: config changes in the file's form, e.g. `learner={"checkpoint_every": 40}`.

    Returns:
        the `RunResult`.

    Raises:
        hal.config_error.ConfigError: a bad config, flag or `out` (the command's exit 2).
        hal.errors.HalError: a device fault stopped the run (it checkpointed; exit 1).
        RunStopped: a signal stopped it (it checkpointed).
    """
    from pointing.cli import run_cmd
    from pointing.run.runner import default_out

    with _config_file(config, overrides) as path:
        argv = ["run"] + _flags(config=path, backend=backend, seed=seed, episodes=episodes,
                                calibration=calibration)
        if resume is not None:
            directory = Path(resume)
            argv += ["--resume", str(directory)]
        else:
            if out is None:
                from pointing.api.robot import load_config

                given = {k: v for k, v in (("backend", backend), ("seed", seed)) if v is not None}
                out = default_out(load_config(path, **given))
            directory = Path(out)
            argv += ["--out", str(directory)]
        code = _quietly(run_cmd.run, _parsed(argv), echo)
    if code != 0:
        raise RunStopped(directory, code)
    return RunResult(directory, Metrics.read(directory))


def evaluate(run_dir: str | Path, *, seed: int | None = None, reach_targets: int | None = None,
             point_targets: int | None = None, method: str | None = None) -> Evaluation:
    """Test a run's learned state on fresh targets, as `pointing evaluate` does.

    Args:
        run_dir: a run directory with a checkpoint.
        seed: the evaluation's own seed (default: the run config's `evaluation.seed`).
        reach_targets: fresh reachable targets (default: the run config's).
        point_targets: fresh out-of-reach targets (default: the run config's).
        method: `truth` or `camera` (default: the run config's `evaluation.method`).

    Returns:
        the `Evaluation`.

    Raises:
        hal.config_error.ConfigError: not a run directory, or a checkpoint this version
            cannot read.
    """
    from pointing.cli.run_cmd import evaluate_run

    return Evaluation.from_json(evaluate_run(Path(run_dir), seed=seed, reach_targets=reach_targets,
                                             point_targets=point_targets, method=method))


def replay(run_dir: str | Path, config: str | Path | None = None) -> Report:
    """Re-run the learner from a run's recording alone, as `pointing replay` does.

    Args:
        run_dir: a run directory with its `session*.mcap`.
        config: a `pointing.toml` whose tables are laid over the run's own (where do these
            settings first change what is learned?); None replays as recorded.

    Returns:
        the replay's `Report`: `identical` (it learned exactly what the checkpoint holds),
        `divergence` (the first request the recording does not hold), `to_json()`.

    Raises:
        hal.config_error.ConfigError: not a run directory, or a missing or unreadable recording.
    """
    from pointing.run.replay import replay as replayed

    return replayed(Path(run_dir), None if config is None else Path(config))


def sweep(seeds: str, configs: Sequence[str | Path] = ("defaults",), *, out: str | Path, jobs: int | None = None,
          echo: bool = False) -> dict[str, Any]:
    """Many seeds on many configs, as `pointing sweep` does; returns the aggregate.

    Args:
        seeds: e.g. `"0-31"` or `"0,3,5-7"`.
        configs: config files; `"defaults"` is the built-in defaults.
        out: the sweep's folder (`DIR/<config>/seed-N`, `DIR/sweep.json`).
        jobs: runs at the same time, 1 to the number of cores (default: the cores).
        echo: print the command's table on stdout.

    Returns:
        the parsed `sweep.json`: `configs`, each with its `runs` and per measure the mean,
        standard deviation, range and a 95 % bootstrap interval.

    Raises:
        hal.config_error.ConfigError: a bad flag or config, or `out` held by another sweep.
        RuntimeError: some runs failed (one line each in the command's output).
    """
    from pointing.sweep import command

    argv = ["sweep", "--seeds", seeds, "--out", str(out)] + [a for c in configs for a in ("--config", str(c))]
    argv += [] if jobs is None else ["--jobs", str(jobs)]
    code = _quietly(command.main, _parsed(argv), echo)
    if code != 0:
        raise RuntimeError(f"{out}: the sweep ended with exit {code}; see {out}/*/seed-*.log")
    result: dict[str, Any] = json.loads((Path(out) / "sweep.json").read_text(encoding="utf-8"))
    return result


def _flags(**values: Any) -> list[str]:
    return [a for key, value in values.items() if value is not None for a in (f"--{key}", str(value))]


def _parsed(argv: list[str]) -> Any:
    from pointing.cli.main import _parser

    return _parser().parse_args(argv)


def _quietly(handler: Any, args: Any, echo: bool) -> int:
    if echo:
        return int(handler(args))
    with contextlib.redirect_stdout(io.StringIO()):
        return int(handler(args))


@contextlib.contextmanager
def _config_file(config: str | Path | Config | None, overrides: dict[str, Any]) -> Iterator[Path | None]:
    """The config as a file the command reads: the path given, or a loaded config (with the
    overrides) written to a temporary pointing.toml for as long as the command runs."""
    from pointing.setup.config import Config

    if not overrides and not isinstance(config, Config):
        yield None if config is None else Path(config)
        return
    import tomli_w

    from pointing.api.robot import load_config
    from pointing.setup.config import as_dict

    resolved = load_config(config, **overrides)
    with tempfile.TemporaryDirectory(prefix="pointing-config-") as tmp:
        path = Path(tmp) / "pointing.toml"
        path.write_text(tomli_w.dumps(as_dict(resolved)), encoding="utf-8")
        yield path

