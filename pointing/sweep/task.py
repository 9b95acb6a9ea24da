"""One run of a sweep, made by `pointing run` itself, and what the sweep keeps of it.

The run is `pointing.run.launch` in the main thread of a process of its own, `python -m
pointing.sweep.task` (`Started`), ended by `pointing.exits.boundary`: the very code path,
error boundary and exit codes of `pointing run --config F --seed N --out D` (or `--resume
D`), with its output going to a log beside the run directory. The runner notes SIGINT / SIGTERM with signal
handlers, which only a main thread may install; the local engine starts the processes
itself, a Dask worker (whose tasks run on threads) through `run_isolated`.
"""

from __future__ import annotations

import ctypes
import dataclasses
import fcntl
import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any

from hal.config_schema import ConfigError, shorten
from hal.files import atomic_write_text
from pointing import exits, logs
from pointing.run.directory import RunDirectory
from pointing.run.launch import RunRequest
from pointing.setup.config import as_dict, load
from pointing.sweep.plan import Task
from pointing.sweep.stop import STOPS
from pointing.sweep.targets import measures

_PR_SET_PDEATHSIG = 1
POLL_S = 0.5  # how soon a run on a Dask worker hears of a stop (its stop file is on a shared file system)


def die_with_parent(parent: int | None = None) -> None:
    """Ask Linux for SIGTERM when the process that started this one dies (a sweep killed with
    kill -9): the run then checkpoints at its next tick and stops, and the next sweep resumes
    it, instead of an orphan finishing it unseen while holding its directory's lock. The
    process must be the parent's own child (not a forkserver's). `parent`: the pid that
    started this one, in case it died before the request was made."""
    if not sys.platform.startswith("linux"):
        return  # only a convenience: without it an orphan finishes its run, which is still correct
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        return
    if parent is not None and os.getppid() != parent:
        os.kill(os.getpid(), signal.SIGTERM)


def record(task: Task, status: str, *, exit_code: int | None = None, error: str | None = None) -> dict[str, Any]:
    """What sweep.json keeps of one run: its evaluation and measures once it finished; a run
    said to be made, resumed or skipped whose metrics are not a finished run's is failed."""
    evaluation = found = None
    if status != "failed":
        try:
            metrics = RunDirectory(Path(task.run_dir)).finished_metrics()
        except ConfigError as exc:
            metrics, status, error = None, "failed", str(exc)
        if metrics is not None and metrics.get("finished"):
            try:
                evaluation, found = metrics.get("evaluation"), measures(metrics)
            except Exception as exc:  # noqa: BLE001 - a metrics.json of another shape, whatever it lacks
                status, error = "failed", shorten(f"{task.run_dir}/{RunDirectory.METRICS}: is not a finished run's "
                                                  f"metrics ({type(exc).__name__}: {exc})")
        elif status != "failed":
            status, error = "failed", error or "the run ended without finished metrics"
    return {"config": task.label, "seed": task.seed, "directory": task.run_dir, "log": task.log, "status": status,
            "exit_code": exit_code, "error": error, "evaluation": evaluation, "measures": found}


def earlier(task: Task) -> dict[str, Any] | None:
    """The record of a run that finished before, None if it has not: skipped when it is this
    task's run, failed when the config it recorded is not this config resolved now (the file
    was edited, or this build's defaults moved, which config hashes leave out on purpose):
    its numbers would not be this config's."""
    directory = RunDirectory(Path(task.run_dir))
    try:
        metrics = directory.finished_metrics()
    except ConfigError:
        return None  # a damaged metrics.json: the run itself refuses and says why
    if not (metrics and metrics.get("finished")):
        return None
    try:
        recorded = _flat(as_dict(directory.load_config()))
    except ConfigError as exc:
        return record(task, "failed", error=str(exc))
    wanted = _flat(as_dict(load(Path(task.config), {"seed": task.seed})))
    changed = sorted(k for k in recorded.keys() | wanted.keys() if recorded.get(k) != wanted.get(k))
    if changed:
        first = changed[0]
        return record(task, "failed", error=f"{task.run_dir}: finished with other config values than this "
                      f"sweep's ({first} = {recorded.get(first)!r} there, {wanted.get(first)!r} now"
                      f"{f', and {len(changed) - 1} more' if len(changed) > 1 else ''}: its file was edited or "
                      "this build's defaults changed); move it away, or sweep into another --out")
    return record(task, "skipped")


def _flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        flat.update(_flat(value, f"{name}.") if isinstance(value, dict) else {name: value})
    return flat


def run(task: Task) -> dict[str, Any]:
    """Make, resume or leave the run of `task`; never raises for a run that fails."""
    directory = RunDirectory(Path(task.run_dir))
    try:
        _wait_for_writer(directory.path)
        before = earlier(task)
        if before is not None:
            return before
        resume = directory.checkpoint.exists()
        if not resume:
            _clear_unstarted(directory)
        request = RunRequest(resume=directory.path) if resume else \
            RunRequest(seed=task.seed, out=directory.path, config=Path(task.config))
        code, error = _launch_logged(request, Path(task.log))
    except OSError as exc:  # the sweep's folder itself cannot be written: say so for this run
        return unwritable(task, exc)
    except ConfigError as exc:  # the sweep's fixed copy of the config was removed or spoilt under it
        return record(task, "failed", error=str(exc))
    if code != 0:
        return record(task, "failed", exit_code=code, error=error or f"exit code {code}")
    return record(task, "resumed" if resume else "made", exit_code=0)


def unwritable(task: Task, exc: OSError) -> dict[str, Any]:
    return record(task, "failed", error=f"{exc.filename or task.run_dir}: {exc.strerror or exc}")


def lost(task: Task, why: str, exit_code: int | None = None) -> dict[str, Any]:
    """The record of a run whose process or worker ended without saying how the run went:
    the run judged from its directory. A run can finish and its process be stopped, or its
    worker lost, before the record was sent: it is finished all the same."""
    finished = record(task, "made")
    if finished["status"] == "made":
        return finished
    return record(task, "failed", exit_code=exit_code, error=shorten(why))


def _wait_for_writer(path: Path) -> None:
    """Block while another process holds the run's lock (an earlier sweep's run that was
    told to stop and is writing its checkpoint), so the run is judged once that is done."""
    if not path.is_dir():
        return
    fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
    finally:
        os.close(fd)  # released: `pointing run` takes the lock itself


def _clear_unstarted(directory: RunDirectory) -> None:
    """A run killed after writing its config but before its first checkpoint has nothing to
    resume, and `pointing run --out` refuses a directory holding a config: start it afresh."""
    for name in (RunDirectory.CONFIG, RunDirectory.EVENTS, RunDirectory.CALIBRATION):
        directory.file(name).unlink(missing_ok=True)


def _launch_logged(request: RunRequest, log: Path) -> tuple[int, str | None]:
    """The run `pointing run` would make of `request`, through the same boundary, its stdout
    and stderr appended to `log`; the exit code and the one line it ended with, if it said one."""
    from pointing.run import launch  # the run's own code, imported in the process that runs it

    log.parent.mkdir(parents=True, exist_ok=True)
    start = log.stat().st_size if log.exists() else 0
    with _output_to(log):
        print(f"$ pointing run {_as_flags(request)}", flush=True)
        code = exits.boundary(lambda: launch.launch(launch.prepare(request)))
    with open(log, "rb") as handle:
        handle.seek(start)
        said = [line for line in handle.read().decode("utf-8", "replace").splitlines() if line.startswith("pointing: ")]
    return code, shorten(said[-1].removeprefix("pointing: ")) if said else None


def _as_flags(request: RunRequest) -> str:
    """The request as `pointing run`'s flags, for the log (what a person would type to repeat it)."""
    if request.resume is not None:
        return f"--resume {request.resume}"
    return f"--seed {request.seed} --out {request.out} --config {request.config}"


@contextmanager
def _output_to(path: Path) -> Iterator[None]:
    """File descriptors 1 and 2, not only sys.stdout: the logging handler and the libraries
    (PyBullet prints from C) write to the descriptors. One run at a time per process."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(path, "ab") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
    try:
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


class Started:
    """The process of one run, `python -m pointing.sweep.task`, and what it printed so far.

    A process group of its own: a Ctrl-C at the terminal reaches the sweep alone, which tells
    each run under way once (`tell`); a run told twice could be stopped again while it writes
    what the first stop keeps. Its stderr (what Python says before the run's own output is
    redirected, a traceback) goes to the run's log. Raises OSError when the log's folder
    cannot be written or the process cannot be started."""

    def __init__(self, task: Task) -> None:
        self.task = task
        log = Path(task.log)
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "ab") as errors:
            self._process = subprocess.Popen(self.command(), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                             stderr=errors, process_group=0)
        assert self._process.stdout is not None
        self._stdout = self._process.stdout
        self._said = bytearray()

    def command(self) -> list[str]:
        return [sys.executable, "-m", "pointing.sweep.task", json.dumps(dataclasses.asdict(self.task)),
                str(os.getpid())]

    def fileno(self) -> int:
        """Readable when the process printed or ended (for a selector or `connection.wait`)."""
        return self._stdout.fileno()

    def read(self) -> bool:
        """Take what the process printed; True once it closed its output (it is ending)."""
        chunk = os.read(self.fileno(), 1 << 16)
        self._said += chunk
        return not chunk

    def tell(self, signum: int) -> None:
        """Pass a stop on: the run checkpoints at its next tick and ends, as `pointing run` does."""
        self._process.send_signal(signum)  # nothing once the process has been waited for

    def record(self) -> dict[str, Any]:
        """The run's record, once `read` said the process is ending."""
        self._stdout.close()
        code = self._process.wait()
        lines = self._said.decode("utf-8", "replace").strip().splitlines()
        try:
            result = json.loads(lines[-1]) if lines else None
        except ValueError:  # cut off mid-line by a kill
            result = None
        if isinstance(result, dict):
            return result
        try:
            how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
        except ValueError:
            how = f"killed by signal {-code}"
        return lost(self.task, f"the run's process ended ({how}) before it said how the run went; "
                               "its log may say why", exit_code=code)

    def end(self) -> None:
        """Stop the run as a kill of the sweep would (SIGTERM) and wait until it has ended."""
        self.tell(signal.SIGTERM)
        self._stdout.close()  # a process still printing gets EPIPE instead of waiting for a reader
        self._process.wait()


def stop_runs(task: Task, signum: int) -> None:
    """Tell the runs of `task`'s sweep, wherever they are, to stop (`run_isolated` looks)."""
    atomic_write_text(Path(task.stop_file), f"{signum}\n")


def clear_stop(stop_file: Path) -> None:
    """A new sweep on the folder: an earlier one's word to stop is not for its runs."""
    stop_file.unlink(missing_ok=True)


def _told(task: Task) -> int | None:
    try:
        text = Path(task.stop_file).read_text(errors="replace")
    except OSError:
        return None
    try:
        signum = int(text)
    except ValueError:
        return signal.SIGTERM
    return signum if signum in STOPS else signal.SIGTERM


def run_isolated(task: Task, poll_s: float = POLL_S) -> dict[str, Any] | None:
    """`run` in a process of its own, for callers on a thread (a Dask worker); the run is
    told when its sweep says stop (`stop_runs`). None when the sweep had stopped before the
    run could start: the run was never begun, and the next sweep begins it."""
    if _told(task) is not None:
        return None
    try:
        started = Started(task)
    except OSError as exc:
        return unwritable(task, exc)
    told = False
    while not (wait([started.fileno()], poll_s) and started.read()):
        signum = _told(task)
        if signum is not None and not told:
            started.tell(signum)
            told = True
    return started.record()


def _main(argv: list[str]) -> None:
    """`python -m pointing.sweep.task TASK_JSON [PARENT_PID]`: the run, then its record as the
    last line of stdout."""
    # A Dask worker may have been started ignoring Ctrl-C (`engines`); the run is told with it.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    logs.configure()
    die_with_parent(int(argv[1]) if len(argv) > 1 else None)
    result = run(Task(**json.loads(argv[0])))
    # A stop that comes now is too late for the run, and must not cut off what is said of it.
    signal.pthread_sigmask(signal.SIG_BLOCK, STOPS)
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    _main(sys.argv[1:])
