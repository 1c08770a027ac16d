"""One interface for running independent evaluations: in this process, or
in local worker processes.

Every stage that fans work out (optimiser batches, load sweeps,
identification cases) goes through :func:`make_executor`, so adding a
backend (a Dask cluster) is one class here. Results always come back in
the order of the inputs, which keeps seeded runs identical whatever the
number of workers.
"""
from __future__ import annotations

import os
import signal
from concurrent.futures import ProcessPoolExecutor


def available_cores() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class SerialExecutor:
    """Evaluate in this process, one item after another."""

    workers = 1

    def map(self, function, items):
        """``[function(item) for item in items]``."""
        return [function(item) for item in items]

    def close(self):
        """Nothing to release."""


def _ignore_interrupts():
    # Ctrl-C reaches the whole process group; only the parent decides what
    # an interrupt means (save and stop), so the workers ignore it.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class ProcessExecutor:
    """Evaluate in a pool of local worker processes (started on first use)."""

    def __init__(self, workers: int):
        self.workers = int(workers)
        self._pool = None

    def map(self, function, items):
        """``[function(item) for item in items]``, spread over the workers, in order."""
        items = list(items)
        if len(items) <= 1:
            return [function(item) for item in items]
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, initializer=_ignore_interrupts)
        chunk = max(1, len(items) // (4 * self.workers))
        return list(self._pool.map(function, items, chunksize=chunk))

    def close(self):
        """Shut the pool down."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def make_executor(workers: int = 1):
    """An executor for ``workers`` processes; ``workers=-1`` means every core.

    Parameters
    ----------
    workers : int
        1 evaluates in this process; more starts a local process pool.

    Returns
    -------
    SerialExecutor or ProcessExecutor
    """
    if workers == -1:
        workers = available_cores()
    if workers < 1:
        raise ValueError("workers must be a positive number of processes, or -1 for every core")
    return SerialExecutor() if workers == 1 else ProcessExecutor(workers)
