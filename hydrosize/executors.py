"""One interface for running independent evaluations: in this process, in
local worker processes, or on a Dask cluster.

Every stage that fans work out (optimiser batches, load sweeps,
identification cases) goes through :func:`make_executor`. Results always
come back in the order of the inputs, which keeps seeded runs identical
whatever the number or kind of workers. The Dask backend uses Dask's own
distributed scheduler (``distributed.Client``); hydrosize must be
importable on the cluster's workers.
"""
from __future__ import annotations

import os
import signal
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from hydrosize import interrupts

__all__ = ["MAX_WORKERS_VARIABLE", "PR_SET_PDEATHSIG", "SHUTDOWN_TIMEOUT_S", "available_cores",
           "DaskExecutor", "ensure_picklable", "make_executor", "max_workers", "ProcessExecutor",
           "SerialExecutor"]


def available_cores() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


# Environment variable that raises (or lowers) the cap on local worker processes.
MAX_WORKERS_VARIABLE = "HYDROSIZE_MAX_WORKERS"


def max_workers() -> int:
    """The most local worker processes a pool starts: the cores this process may
    use, or the value of ``HYDROSIZE_MAX_WORKERS``.

    More processes than cores only share them, and each holds a simulator's
    memory (``--workers 100000`` once exhausted the machine's).

    Raises
    ------
    UserError
        ``HYDROSIZE_MAX_WORKERS`` is not a positive integer.
    """
    value = os.environ.get(MAX_WORKERS_VARIABLE)
    if value is None:
        return available_cores()
    if not value.strip().isdigit() or int(value) < 1:
        from hydrosize.errors import UserError
        raise UserError(f"{MAX_WORKERS_VARIABLE}={value!r}: give a positive number of worker processes")
    return int(value)


class SerialExecutor:
    """Evaluate in this process, one item after another."""

    workers = 1

    def map(self, function, items):
        """``[function(item) for item in items]``.

        Parameters
        ----------
        function : callable
            Called on each item.
        items : iterable
            The inputs, each evaluated in turn.
        """
        return [function(item) for item in items]

    def as_completed(self, function, items):
        """``(index, function(item))`` for each item, as each finishes (here: in order).

        Parameters
        ----------
        function : callable
            Called on each item.
        items : iterable
            The inputs.
        """
        for index, item in enumerate(items):
            yield index, function(item)

    def close(self):
        """Nothing to release."""


# A worker still running this long after its pool was shut down is terminated, s.
SHUTDOWN_TIMEOUT_S = 10.0
# prctl's option asking the kernel to signal a process when its parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1


def _worker_init():
    # Ctrl-C reaches the whole process group; only the parent decides what
    # an interrupt means (save and stop), so the workers ignore it (and forget
    # the parent's handler and what it had received, inherited by the fork).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    interrupts.disarm()
    # A parent killed outright (kill -9) cannot shut its pool down: have the
    # kernel end the workers with it, so none lives on holding the caller's pipes.
    parent = os.getppid()
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):  # not Linux: the pool's own shutdown is all there is
        pass
    if os.getppid() != parent:  # the parent died before the request was in place
        os._exit(1)


def ensure_picklable(function, what: str = "the function"):
    """Raise a clear ValueError if ``function`` cannot be sent to worker processes.

    A lambda or a function defined inside another cannot be pickled; sent to a
    process pool, it fails inside the pool's feeder thread, which can leave the
    pool hanging at shutdown.

    Parameters
    ----------
    function : callable
        The function to be sent.
    what : str, optional
        What the message calls it (``"the objective"``); default ``"the function"``.
    """
    import pickle

    try:
        pickle.dumps(function)
    except Exception as error:  # pickle raises several kinds (PicklingError, AttributeError, TypeError)
        raise ValueError(f"{what} cannot be sent to worker processes ({type(error).__name__}: {error}); define "
                         f"it at module level (not a lambda or a function inside another), or use workers=1") \
            from None


class ProcessExecutor:
    """Evaluate in a pool of local worker processes (started on first use).

    Parameters
    ----------
    workers : int
        Worker processes in the pool (not capped here: :func:`make_executor` caps it at
        :func:`max_workers`).
    """

    def __init__(self, workers: int):
        self.workers = int(workers)
        self._pool = None

    def map(self, function, items):
        """``[function(item) for item in items]``, spread over the workers, in order.

        Parameters
        ----------
        function : callable
            Called on each item; it must pickle (:func:`ensure_picklable`), and so must
            the items and results. Fewer than two items are evaluated in this process.
        items : iterable
            The inputs.

        Raises
        ------
        UserError
            A worker process ended abruptly.
        """
        items = list(items)
        if len(items) <= 1:
            return [function(item) for item in items]
        ensure_picklable(function)
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_init)
        chunk = max(1, len(items) // (4 * self.workers))
        results = []
        try:
            for result in self._pool.map(function, items, chunksize=chunk):
                results.append(result)
                interrupts.check()  # a Ctrl-C or SIGTERM stops the wait as each result comes in
        except BrokenProcessPool:
            from hydrosize.errors import UserError
            raise UserError("a worker process ended abruptly (killed, or out of memory); the run cannot go on "
                            "and its results so far are lost") from None
        return results

    def as_completed(self, function, items):
        """``(index, function(item))`` for each item as each finishes, in the order they finish;
        the items not started when the caller stops (a signal, a closed generator) are cancelled.

        Parameters
        ----------
        function : callable
            Called on each item; it must pickle, and so must the items and results.
        items : iterable
            The inputs.

        Raises
        ------
        UserError
            A worker process ended abruptly (the results yielded before stand).
        """
        from concurrent.futures import FIRST_COMPLETED, wait

        items = list(items)
        ensure_picklable(function)
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_worker_init)
        futures = {self._pool.submit(function, item): index for index, item in enumerate(items)}
        pending = set(futures)
        try:
            while pending:
                # A short wait, so a signal is acted on while every worker is busy.
                done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                for future in sorted(done, key=futures.get):
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        from hydrosize.errors import UserError
                        raise UserError("a worker process ended abruptly (killed, or out of memory); the run "
                                        "cannot go on") from None
                    yield futures[future], result
                interrupts.check()
        finally:
            for future in pending:
                future.cancel()

    def close(self):
        """Shut the pool down; a worker still busy after :data:`SHUTDOWN_TIMEOUT_S` is terminated."""
        if self._pool is None:
            return
        pool, self._pool = self._pool, None
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.join(SHUTDOWN_TIMEOUT_S)
            if process.is_alive():
                process.terminate()
                process.join(1.0)
            if process.is_alive():
                process.kill()


class DaskExecutor:
    """Evaluate on a Dask cluster: a scheduler address (``tcp://host:port``)
    or a ``distributed`` cluster object such as ``LocalCluster``.

    Parameters
    ----------
    scheduler : str or distributed cluster
        The scheduler's address or the cluster object, as ``distributed.Client`` takes it.

    Raises
    ------
    UserError
        The ``distributed`` package is missing, or the scheduler cannot be reached within 10 s.
    """

    def __init__(self, scheduler):
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - distributed is a test dependency
            from hydrosize.errors import UserError
            raise UserError("--scheduler needs Dask's distributed package: pip install distributed") from None
        try:
            self.client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as error:
            from hydrosize.errors import UserError
            raise UserError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None

    @property
    def workers(self) -> int:
        """Workers the scheduler knows of now."""
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    def map(self, function, items):
        """``[function(item) for item in items]`` on the cluster, in order.

        Parameters
        ----------
        function : callable
            Called on each item, on the cluster's workers (each call a separate task,
            ``pure=False``: none is taken from a cache).
        items : iterable
            The inputs.
        """
        futures = self.client.map(function, list(items), pure=False)
        return self.client.gather(futures)

    def as_completed(self, function, items):
        """``(index, function(item))`` for each item as each finishes on the cluster; a task
        whose worker was lost past Dask's retries yields the exception it raised
        (``distributed``'s ``KilledWorker``) in place of a result, for the caller to record.

        Parameters
        ----------
        function : callable
            Called on each item on the cluster's workers (``pure=False``).
        items : iterable
            The inputs.
        """
        from distributed import as_completed

        futures = self.client.map(function, list(items), pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        remaining = set(index)
        try:
            for future in as_completed(futures):
                remaining.discard(future.key)
                try:
                    result = future.result()
                except Exception as error:  # a lost worker (KilledWorker), or the task's own exception
                    result = error
                yield index[future.key], result
                interrupts.check()
        finally:
            for future in futures:
                if future.key in remaining:
                    future.cancel()

    def close(self):
        """Disconnect from the scheduler (the cluster keeps running)."""
        self.client.close()


def make_executor(workers: int = 1, scheduler=None):
    """An executor for ``workers`` local processes, or for a Dask cluster.

    Parameters
    ----------
    workers : int
        1 evaluates in this process; more starts a local process pool (at
        most :func:`max_workers`: the cores, unless ``HYDROSIZE_MAX_WORKERS``
        says otherwise); -1 means every core. Ignored when ``scheduler`` is given.
    scheduler : str or distributed cluster, optional
        A Dask scheduler address (``tcp://host:port``) or cluster object.

    Returns
    -------
    SerialExecutor, ProcessExecutor or DaskExecutor
    """
    if scheduler is not None:
        return DaskExecutor(scheduler)
    if workers == -1:
        workers = available_cores()
    if workers < 1:
        raise ValueError("workers must be a positive number of processes, or -1 for every core")
    workers = min(workers, max_workers())  # the results do not depend on it
    return SerialExecutor() if workers == 1 else ProcessExecutor(workers)
