"""One run of a sweep, made by `pointing run` itself, and what the sweep keeps of it.

The run is `pointing.run.launch` in the main thread of a warm worker process, `python -m
pointing.sweep.task --worker` (`Worker`, one run at a time, `Started` for each), ended by
`pointing.exits.boundary`: the very code path, error boundary and exit codes of `pointing run
--config F --seed N --out D` (or `--resume D`), with its output going to a log beside the run
directory. The runner notes SIGINT / SIGTERM with signal handlers, which only a main thread
may install; the local engine keeps the workers itself, a Dask worker (whose tasks run on
threads) through `run_isolated`."""

from __future__ import annotations

import ctypes
import dataclasses
import fcntl
import json
import os
import signal
import subprocess
import sys
import threading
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


def run(task: Task, evaluations: int | None = None) -> dict[str, Any]:
    """Make, resume or leave the run of `task`, its evaluation in at most `evaluations`
    processes (None: the run's own default); never raises for a run that fails."""
    directory = RunDirectory(Path(task.run_dir))
    try:
        _wait_for_writer(directory.path)
        before = earlier(task)
        if before is not None:
            return before
        resume = directory.checkpoint.exists()
        if not resume:
            _clear_unstarted(directory)
        request = RunRequest(resume=directory.path, evaluation_workers=evaluations) if resume else \
            RunRequest(seed=task.seed, out=directory.path, config=Path(task.config), evaluation_workers=evaluations)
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


class Worker:
    """A warm process for runs, `python -m pointing.sweep.task --worker`: it keeps its imports
    (numpy, PyBullet, OpenCV, matplotlib, the stack's own modules: about a second of CPU a
    run spent again in a fresh process) and makes the runs it is given one at a time, each in
    its main thread exactly as `python -m pointing.sweep.task` makes one, its record a line on
    stdout. Nothing a run keeps outlives it in the process: its world, its PyBullet client,
    its directory's lock and its figures are closed with it, and every run draws from its own
    seeded generators; the sweep's tests check that its runs are the runs made alone.

    A process group of its own: a Ctrl-C at the terminal reaches the sweep alone, which tells
    each run under way once (`Started.tell`); a run told twice could be stopped again while it
    writes what the first stop keeps. Its stderr (what Python says before a run's own output
    is redirected, a traceback) goes to the log of the run it was started for. `evaluations`:
    the processes each run's evaluation may use (the cores this worker owns); None: the run's
    own default. Raises OSError when the log's folder cannot be written or the process cannot
    be started."""

    def __init__(self, log: Path, evaluations: int | None = None) -> None:
        self.evaluations = evaluations
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "ab") as errors:
            self._process = subprocess.Popen(self.command(), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                             stderr=errors, process_group=0)
        assert self._process.stdin is not None and self._process.stdout is not None
        self._stdin, self._stdout = self._process.stdin, self._process.stdout

    def command(self) -> list[str]:
        extra = [] if self.evaluations is None else ["--evaluations", str(self.evaluations)]
        return [sys.executable, "-m", "pointing.sweep.task", "--worker", str(os.getpid()), *extra]

    def give(self, task: Task, last: bool) -> None:
        """The next run; `last`: no other will follow, and the process ends after it."""
        try:
            self._stdin.write((json.dumps(dataclasses.asdict(task)) + "\n").encode())
            self._stdin.flush()
            if last:
                self._stdin.close()
        except BrokenPipeError:
            pass  # it has ended: its record, read from its output, says how its run went

    def retire(self) -> None:
        """No more runs: an idle worker ends at once, a busy one after its run."""
        if not self._stdin.closed:
            try:
                self._stdin.close()
            except BrokenPipeError:
                pass

    def fileno(self) -> int:
        return self._stdout.fileno()

    def alive(self) -> bool:
        """Whether it can take another run."""
        return self._process.poll() is None and not self._stdin.closed

    def signal(self, signum: int) -> None:
        self._process.send_signal(signum)  # nothing once the process has been waited for

    def ended(self) -> int:
        """Wait for the process to end; its exit code (negative: the signal that ended it)."""
        self._stdout.close()  # a process still printing gets EPIPE instead of waiting for a reader
        self.retire()
        return self._process.wait()


class Started:
    """One run under way on a `Worker` (a worker of its own unless one is given), and what
    the worker printed of it so far: readable (a selector, `connection.wait`) when it did.
    Raises OSError when a new worker cannot be started."""

    def __init__(self, task: Task, worker: Worker | None = None) -> None:
        self.task = task
        self.worker = worker or Worker(Path(task.log))
        self.worker.give(task, last=worker is None)
        self._said = bytearray()
        self._closed = False

    def fileno(self) -> int:
        """Readable when the worker printed or ended."""
        return self.worker.fileno()

    def read(self) -> bool:
        """Take what the worker printed; True once the run's record is in (its line ended) or
        the worker closed its output (it is ending)."""
        chunk = os.read(self.fileno(), 1 << 16)
        self._said += chunk
        self._closed = not chunk
        return self._closed or self._said.endswith(b"\n")

    def tell(self, signum: int) -> None:
        """Pass a stop on: the run checkpoints at its next tick and ends, as `pointing run` does."""
        self.worker.signal(signum)

    def record(self) -> dict[str, Any]:
        """The run's record, once `read` said it is in or the worker is ending."""
        lines = self._said.decode("utf-8", "replace").strip().splitlines()
        try:
            result = json.loads(lines[-1]) if lines and not self._closed else None
        except ValueError:
            result = None
        if isinstance(result, dict):
            return result
        code = self.worker.ended()
        try:
            how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
        except ValueError:
            how = f"killed by signal {-code}"
        return lost(self.task, f"the run's process ended ({how}) before it said how the run went; "
                               "its log may say why", exit_code=code)

    def end(self) -> None:
        """Stop the run as a kill of the sweep would (SIGTERM) and wait until its worker has ended."""
        self.tell(signal.SIGTERM)
        self.worker.ended()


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


_kept: dict[int, Worker] = {}  # a warm worker per thread of this process that makes runs (a Dask worker's)


def run_isolated(task: Task, poll_s: float = POLL_S, evaluations: int | None = None) -> dict[str, Any] | None:
    """`run` on a warm `Worker` of this thread (started for the first run, kept for the next),
    for callers on a thread (a Dask worker); the run is told when its sweep says stop
    (`stop_runs`). Its evaluation gets `evaluations` processes, by default this machine's
    cores shared out over the threads of the Dask worker it runs on. None when the sweep had
    stopped before the run could start: the run was never begun, and the next sweep begins it."""
    if _told(task) is not None:
        return None
    thread = threading.get_ident()
    worker = _kept.pop(thread, None)
    try:
        started = Started(task, worker if worker is not None and worker.alive()
                          else Worker(Path(task.log), evaluations or _cores_per_thread()))
    except OSError as exc:
        return unwritable(task, exc)
    told = False
    while not (wait([started.fileno()], poll_s) and started.read()):
        signum = _told(task)
        if signum is not None and not told:
            started.tell(signum)
            told = True
    result = started.record()
    if started.worker.alive():
        _kept[thread] = started.worker
    return result


def end_kept_workers() -> None:
    """End this process's warm workers (`run_isolated`'s), idle ones at once: a sweep on a
    cluster leaves no process of its own behind on the cluster's workers."""
    while _kept:
        _kept.popitem()[1].ended()


def _cores_per_thread() -> int | None:
    """This machine's cores over the threads of the Dask worker this runs on; None off Dask."""
    try:
        from distributed import get_worker

        threads = get_worker().state.nthreads
    except (ImportError, ValueError, AttributeError):
        return None
    return max(1, (os.cpu_count() or 1) // max(threads, 1))


def _main(argv: list[str]) -> None:
    """`python -m pointing.sweep.task --worker [PARENT_PID] [--evaluations N]`: runs, one JSON
    task a line on stdin, each record a line on stdout, until stdin ends (`Worker`)."""
    # A Dask worker may have been started ignoring Ctrl-C (`engines`); the run is told with it.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    logs.configure()
    args = argv[1:] if argv[:1] == ["--worker"] else argv
    evaluations = None
    if "--evaluations" in args:
        at = args.index("--evaluations")
        evaluations, args = int(args[at + 1]), args[:at] + args[at + 2:]
    die_with_parent(int(args[0]) if args else None)
    # Between runs a stop is held: one that came as a record was sent is for the run that
    # ended, and the sweep starts nothing after a stop (a worker told then ends with its input).
    signal.pthread_sigmask(signal.SIG_BLOCK, STOPS)
    for line in sys.stdin:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, STOPS)
        result = run(Task(**json.loads(line)), evaluations)
        # A stop that comes now is too late for the run, and must not cut off what is said of it.
        signal.pthread_sigmask(signal.SIG_BLOCK, STOPS)
        print(json.dumps(result), flush=True)


if __name__ == "__main__":
    _main(sys.argv[1:])
