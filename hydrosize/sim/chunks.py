"""Long numba kernels run in chunks, so a Ctrl-C or SIGTERM is acted on
between them by Python (:func:`hydrosize.interrupts.check`), never inside
compiled code.

A chunk is sized by the wall time the last one took, aiming at
:data:`CHUNK_TARGET_S`; the kernels carry all their state across chunks, so
the size never changes the answer (``tests/test_chunked_kernels.py``).
"""
from __future__ import annotations

import time

from hydrosize import interrupts

__all__ = ["CHUNK_TARGET_S", "FIRST_CHUNK", "MAX_GROWTH", "chunk_ends"]

# The first chunk, in the kernel's units (steps, samples): small, since a step
# may cost anything from 0.3 us (RK4) to about 1 ms (TR-BDF2 halving ten times).
FIRST_CHUNK = 1024
# Wall time a chunk aims at, s: an interrupt waits at most about this long.
CHUNK_TARGET_S = 0.1
# The most a chunk grows over the last one (a quiet stretch says little about the next).
MAX_GROWTH = 32


def chunk_ends(done, total, first=FIRST_CHUNK, target_s=CHUNK_TARGET_S):
    """Yield the end of each chunk of the work from ``done()`` to ``total``,
    acting on a pending signal before each (:func:`hydrosize.interrupts.check`).

    Parameters
    ----------
    done : callable
        ``done() -> int``: the work done so far (the kernel's own counter, which
        may run past a chunk's end).
    total : int
        The work of the whole run.
    first : int
        The first chunk's size.
    target_s : float or None
        Wall time each later chunk aims at; None keeps every chunk at ``first``.
    """
    size = int(first)
    while True:
        start = int(done())
        if start >= total:
            return
        interrupts.check()
        started = time.perf_counter()
        yield min(total, start + size)
        if target_s is None:
            continue
        elapsed = time.perf_counter() - started
        if elapsed <= 0.0:
            size *= MAX_GROWTH
        else:
            size = max(1, min(size * MAX_GROWTH, int(size * target_s / elapsed)))
