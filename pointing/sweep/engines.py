"""Where a sweep's runs are made: processes on this machine, or Dask workers.

An engine hands out tasks and yields each run's record as it ends, in the order they end; a
run that fails is a record too, so one bad run never stops the others. Once the sweep's
`Stop` has noted a signal, no run starts, the runs under way are told, and the records of
those that end still come: the iterator ends when the last run under way has ended.
"""

from __future__ import annotations

import os
import selectors
from collections import deque
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol

from hal.config_schema import ConfigError
from pointing.sweep import task as one
from pointing.sweep.plan import Task
from pointing.sweep.stop import Stop

CLUSTER_EXTRA = "pip install 'pointing-stack[cluster]'"


class Engine(Protocol):
    slots: int  # runs made at the same time, for the progress line

    def __enter__(self) -> Engine: ...

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None: ...

    def results(self, tasks: list[Task], stop: Stop) -> Iterator[dict[str, Any]]: ...


def _failed(task: Task, exc: BaseException) -> dict[str, Any]:
    return one.lost(task, f"the run's worker failed: {type(exc).__name__}: {exc}")


class Local:
    """`slots` warm worker processes (`task.Worker`), each making one run at a time, in its
    main thread as `pointing run` makes it, and keeping its imports from one run to the next.
    A run is given to a worker only when one is free: it waits in the sweep, not in a pool's
    queue, so a stop leaves nothing queued elsewhere to start. Each run's evaluation gets the
    cores its worker owns (all of them shared out over the slots), so that no evaluation's
    processes oversubscribe the machine. A worker asks Linux for SIGTERM when the sweep dies
    (`task.die_with_parent`); a worker that ended (killed with its run) is replaced."""

    def __init__(self, jobs: int | None) -> None:
        cores = os.cpu_count() or 1
        self.slots = jobs or cores
        self.evaluations = max(1, cores // self.slots)
        self._idle: list[one.Worker] = []
        self._running: list[one.Started] = []

    def __enter__(self) -> Local:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        # Runs are left here only when the sweep itself failed: they stop as a kill of the
        # sweep would stop them, and are waited for, so that none writes on unseen.
        while self._running:
            self._running.pop().end()
        while self._idle:
            self._idle.pop().ended()

    def _start(self, task: Task) -> one.Started:
        return one.Started(task, self._idle.pop() if self._idle else one.Worker(Path(task.log), self.evaluations))

    def results(self, tasks: list[Task], stop: Stop) -> Iterator[dict[str, Any]]:
        queue = deque(tasks)
        told = False
        while self._running or (queue and stop.signum is None):
            while queue and stop.signum is None and len(self._running) < self.slots:
                task = queue.popleft()
                try:
                    self._running.append(self._start(task))
                except OSError as exc:
                    yield one.unwritable(task, exc)
            if stop.signum is not None and not told:
                for started in self._running:
                    started.tell(stop.signum)
                told = True
            if not self._running:
                continue
            with selectors.DefaultSelector() as selector:
                selector.register(stop, selectors.EVENT_READ)
                for started in self._running:
                    selector.register(started, selectors.EVENT_READ, started)
                ready = [key.data for key, _ in selector.select()]
            for started in ready:
                if started is None:
                    stop.clear()
                elif started.read():
                    self._running.remove(started)
                    result = started.record()
                    if started.worker.alive():
                        self._idle.append(started.worker)
                    yield result
            if stop.signum is not None or not queue:
                while self._idle:  # nothing more for them
                    self._idle.pop().ended()


class Dask:
    """`distributed`: a LocalCluster of `jobs` single-threaded workers, or the scheduler at
    `scheduler` (a lab's cluster, e.g. started by dask-jobqueue). Each run is made in the
    main thread of a warm process that the worker's thread keeps (`task.run_isolated`,
    `task.Worker`), since Dask runs tasks on threads and the runner's signal handlers need a
    main thread. The LocalCluster's workers are threads of the sweep's process: they only
    hand a run to its process and wait, so worker processes of their own (each importing
    Dask and our code again, beside a nanny) would be start-up and nothing else. A stop
    reaches the runs through the run folders, which a cluster's workers share with the
    sweep: a process on another machine cannot be sent a signal."""

    def __init__(self, jobs: int | None, scheduler: str | None) -> None:
        try:
            import distributed
        except ImportError:
            raise ConfigError("--engine", "dask", f"needs Dask distributed, the optional extra 'cluster': "
                                                  f"{CLUSTER_EXTRA}") from None
        self._distributed = distributed
        self.jobs, self.scheduler = jobs or os.cpu_count() or 1, scheduler
        self.slots = self.jobs
        self._cluster: Any = None
        self._client: Any = None

    def __enter__(self) -> Dask:
        d = self._distributed
        if self.scheduler is None:
            # No dashboard: its port would clash with any other Dask user of the machine.
            self._cluster = d.LocalCluster(n_workers=self.jobs, threads_per_worker=1, processes=False,
                                           dashboard_address=None)
            self._client = d.Client(self._cluster)
        else:
            try:
                self._client = d.Client(self.scheduler, timeout="30s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise ConfigError("--scheduler", self.scheduler, f"no Dask scheduler reached there ({exc})") from None
        self.slots = max(sum(self._client.nthreads().values()), 1)
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._client is not None:
            try:
                self._client.run(one.end_kept_workers)  # the warm workers of this sweep's runs
            except Exception:  # noqa: BLE001 - a cluster that went away took its workers with it
                pass
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    def results(self, tasks: list[Task], stop: Stop) -> Iterator[dict[str, Any]]:
        if not tasks or stop.signum is not None:
            return
        # pure=False: a run is not a cacheable value of its arguments (a resumed run differs).
        # A LocalCluster's workers share this machine's cores; a cluster's own say what they own.
        evaluations = max(1, (os.cpu_count() or 1) // self.jobs) if self._cluster is not None else None
        futures = self._client.map(one.run_isolated, tasks, pure=False, key=[_key(t) for t in tasks],
                                   evaluations=evaluations)
        owner = dict(zip([f.key for f in futures], tasks))
        pending = set(futures)
        told = False
        while pending:
            if stop.signum is not None and not told:
                # Through the run folders the workers share: a queued task then ends without
                # starting its run, and one under way tells its run (`task.run_isolated`).
                one.stop_runs(tasks[0], stop.signum)
                told = True
            try:
                done, pending = self._distributed.wait(pending, timeout=one.POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                if told and not self._client.nthreads():
                    # A cluster's workers that a Ctrl-C at their own terminal ended: no task
                    # will run, and their runs were told by their end.
                    break
                continue  # to look at the stop again: a signal only notes itself
            for future in done:
                try:
                    result = future.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker is that run's failure
                    result = _failed(owner[future.key], exc)
                if result is not None:
                    yield result
        for future in pending:  # given up on: a run may still have finished before its worker ended
            judged = one.lost(owner[future.key], "its worker ended")
            if judged["status"] != "failed":
                yield judged


def _key(task: Task) -> str:
    """A readable task name on Dask's dashboard, unique per sweep call."""
    return f"run-{task.label}-seed-{task.seed}-{os.getpid()}-{id(task)}"


def engine(name: str, jobs: int | None, scheduler: str | None) -> Engine:
    """The engine `--engine` names. Raises ConfigError for Dask without its extra."""
    if name == "dask":
        return Dask(jobs, scheduler)
    return Local(jobs)
