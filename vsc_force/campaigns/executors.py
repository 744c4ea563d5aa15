"""Where the runs execute: one interface, a local process pool or a Dask cluster.

:class:`ProcessPool` (the default: one process per core, started by ``spawn``) survives a
killed worker: it starts a new pool and sends the runs that had not finished again (up to
``max_restarts`` times). :class:`DaskCluster` sends the same tasks to a Dask distributed
scheduler (``--scheduler tcp://host:8786``; the optional extra ``cluster``), which moves
the runs of a lost worker to the others. Each worker process loads the robot once and keeps
the compiled kernels (see :mod:`vsc_force.campaigns.runner`). :class:`InProcess` runs
them here, one by one.
"""

from __future__ import annotations

import multiprocessing
import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from concurrent.futures import ProcessPoolExecutor as _Pool
from concurrent.futures.process import BrokenProcessPool

from .runner import RunTask, run_task
from .store import CampaignError


class Executor(ABC):
    """Runs tasks and yields their rows as they finish (in any order)."""

    workers: int = 1
    name: str = "executor"
    lost: int = 0
    """Runs given up because their worker died (never written; ``--resume`` runs them)."""

    @abstractmethod
    def run(self, tasks: Sequence[RunTask]) -> Iterator[dict]:
        """Yield one row per task as it finishes."""

    def map(self, tasks: Sequence[RunTask]) -> list[dict]:
        """The rows of the tasks, in the tasks' order (a lost run is missing)."""
        rows = {(r["tag"], r["index"]): r for r in self.run(tasks)}
        return [rows[(t.tag, t.index)] for t in tasks if (t.tag, t.index) in rows]

    def close(self) -> None:  # noqa: B027 - an executor may hold nothing
        """Release the workers."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class InProcess(Executor):
    """Runs the tasks one after the other in this process (debugging, tests).

    Args:
        function: The task function (``run_task``; a test may wrap it).
    """

    def __init__(self, function: Callable[[RunTask], dict] = run_task):
        self.workers, self.name, self.function = 1, "this process", function

    def run(self, tasks: Sequence[RunTask]) -> Iterator[dict]:
        """Yield the rows in the tasks' order."""
        for task in tasks:
            yield self.function(task)


class ProcessPool(Executor):
    """A local pool of worker processes.

    Args:
        workers: Number of processes (default: the machine's cores).
        max_restarts: New pools started after a worker dies before giving up.
        function: The task function (``run_task``; a test may wrap it).
    """

    def __init__(self, workers: int | None = None, max_restarts: int = 3,
                 function: Callable[[RunTask], dict] = run_task):
        self.workers = int(workers or os.cpu_count() or 1)
        if self.workers < 1:
            raise CampaignError(f"--workers must be at least 1, got {workers}")
        self.name = f"process pool ({self.workers} worker{'s' * (self.workers > 1)})"
        self.max_restarts = max_restarts
        self.function = function
        self._pool: _Pool | None = None

    def _new_pool(self) -> _Pool:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = _Pool(max_workers=self.workers,
                           mp_context=multiprocessing.get_context("spawn"))
        return self._pool

    def run(self, tasks: Sequence[RunTask]) -> Iterator[dict]:
        """Yield one row per task as it finishes; a dead worker's runs are sent again."""
        pending = list(tasks)
        restarts = 0
        pool = self._pool or self._new_pool()
        while pending:
            futures = {pool.submit(self.function, t): t for t in pending}
            broken = False
            not_done = set(futures)
            while not_done:
                done, not_done = wait(not_done, return_when=FIRST_COMPLETED)
                for fut in done:
                    try:
                        row = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    pending.remove(futures[fut])
                    yield row
            if broken:
                restarts += 1
                if restarts > self.max_restarts:
                    self.lost += len(pending)
                    raise CampaignError(
                        f"worker processes died {restarts} times; the finished runs are "
                        "saved; run the campaign again with --resume")
                pool = self._new_pool()

    def close(self) -> None:
        """Shut the pool down (cancels runs not started)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskCluster(Executor):
    """A Dask distributed cluster (``pip install "vsc-force[cluster]"``).

    Args:
        scheduler: The scheduler's address (``tcp://host:8786``) or a ``distributed.Client``.
        timeout: Seconds to wait for the scheduler.

    Raises:
        CampaignError: ``distributed`` is not installed (names the extra) or the
            scheduler cannot be reached.
    """

    def __init__(self, scheduler, timeout: float = 30.0):
        try:
            import distributed
        except ImportError:
            raise CampaignError('--scheduler needs Dask distributed, the optional extra '
                                '"cluster": pip install "vsc-force[cluster]"') from None
        self._distributed = distributed
        if hasattr(scheduler, "submit"):
            self.client, self._own = scheduler, False
        else:
            try:
                self.client = distributed.Client(str(scheduler), timeout=timeout)
            except (OSError, TimeoutError) as err:
                raise CampaignError(f"--scheduler {scheduler}: cannot reach the Dask "
                                    f"scheduler ({err})") from None
            self._own = True
        self.workers = max(1, sum(self.client.nthreads().values()))
        self.name = f"Dask cluster at {self.client.scheduler.address} ({self.workers} threads)"

    def run(self, tasks: Sequence[RunTask]) -> Iterator[dict]:
        """Yield one row per task as it finishes; a run whose workers all died is lost."""
        dd = self._distributed
        futures = self.client.map(run_task, list(tasks), pure=False)
        try:
            for fut in dd.as_completed(futures):
                try:
                    row = fut.result()
                except dd.KilledWorker:
                    self.lost += 1
                    continue
                yield row
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        """Disconnect from the scheduler (the cluster keeps running)."""
        if self._own:
            self.client.close()


def make_executor(workers: int | None = None, scheduler=None) -> Executor:
    """The executor the arguments ask for: a Dask cluster when ``scheduler`` is given."""
    if scheduler:
        return DaskCluster(scheduler)
    return ProcessPool(workers)
