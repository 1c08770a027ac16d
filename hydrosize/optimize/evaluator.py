"""Counted, bounded, batched objective evaluation shared by MNM, PSO and CMA-ES.

The evaluator is where the optimisers' promises are kept: no point
outside the box reaches the objective, the evaluation budget and the
target value stop a run wherever it is, every evaluated point is recorded
in order (so a run can be resumed by replaying its history), and batches
go to the executor together.
"""
from __future__ import annotations

import numpy as np

__all__ = ["clear_stop", "Evaluator", "request_stop", "StopOptimisation"]


class StopOptimisation(Exception):
    """Raised inside an optimiser to end the run; ``reason`` says why.

    Parameters
    ----------
    reason : str
        Why the run stopped (the result's ``message``).
    success : bool
        Whether the stop counts as success (a target or the callback: True; the
        budget or an interruption: False).
    incomplete : bool, optional
        True for a run cut short that can be resumed (an interruption); default False.
    """

    def __init__(self, reason: str, success: bool, incomplete: bool = False):
        super().__init__(reason)
        self.reason = reason
        self.success = success
        self.incomplete = incomplete


class _StopRequest:
    requested = False


_STOP = _StopRequest()


def request_stop():
    """Ask the running optimisation to stop at the next evaluation and
    return what it has, marked incomplete. Safe to call from a signal
    handler: it only sets a flag (raising inside compiled code is not)."""
    _STOP.requested = True


def clear_stop():
    """Forget an earlier :func:`request_stop`."""
    _STOP.requested = False


def _check_stop():
    if _STOP.requested:
        raise StopOptimisation("interrupted", False, incomplete=True)


class Evaluator:
    """Evaluate an objective on batches of points inside ``[lower, upper]``.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> float`` for one point ``x`` of shape ``(n,)``, or with
        ``vectorized=True`` ``fun(X) -> (m,)`` for a batch ``X`` of shape ``(m, n)``.
    lower, upper : ndarray
        The box.
    vectorized : bool, optional
        ``fun`` takes a whole batch in one call (in this process, not through the
        executor); default False.
    executor : object with ``map(function, items)`` and ``workers``
        Where non-vectorised batches are evaluated.
    max_evals : int, optional
        Budget: the evaluation that would exceed it is not made.
    target : float, optional
        Stop as soon as an objective value at or below it is found.
    callback : callable, optional
        ``callback(x_best, f_best, nfev)`` after every batch; returning True stops.
    replay : dict, optional
        ``{x.tobytes(): f}`` of a previous, interrupted run: these points are
        not evaluated again (they are still counted, so a resumed run
        retraces the interrupted one exactly). The objective is taken to be
        deterministic: a point met twice is computed once and counted twice.
    progress : callable, optional
        ``progress(nfev, f_best, run_index)`` after every batch (a progress bar).
    """

    def __init__(self, fun, lower, upper, executor, *, vectorized=False, max_evals=None,
                 target=None, callback=None, replay=None, progress=None):
        self.fun = fun
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.executor = executor
        self.vectorized = vectorized
        self.max_evals = max_evals
        self.target = target
        self.callback = callback
        self.progress = progress
        self._known = dict(replay or {})
        self.xs: list[np.ndarray] = []
        self.fs: list[float] = []
        self.run_of_eval: list[int] = []
        self.runs: list[dict] = []
        self.best_x = None
        self.best_f = np.inf
        self.calls = 0

    @property
    def nfev(self) -> int:
        """Evaluations made (or replayed) so far."""
        return len(self.fs)

    @property
    def spare_workers(self) -> int:
        """Workers idle while one point is evaluated (room for prefetching)."""
        return 0 if self.vectorized else max(0, getattr(self.executor, "workers", 1) - 1)

    # ------------------------------------------------------------------ runs
    def begin_run(self, start, kind: str):
        """Open a record for one local run (or the swarm) starting at ``start``.

        Parameters
        ----------
        start : array_like
            The run's starting point, shape ``(n,)``.
        kind : str
            What the run is: ``"nelder-mead"``, ``"projection"``, ``"line"``,
            ``"swarm"``, ``"polish"`` or ``"cma-es"``.
        """
        self.runs.append({"kind": kind, "start": np.array(start, dtype=float), "first_eval": self.nfev,
                          "x": None, "fun": np.inf, "nit": 0})

    def end_run(self, x, fun, nit):
        """Close the current run's record with its local minimiser.

        Parameters
        ----------
        x : array_like
            The run's best point, shape ``(n,)``.
        fun : float
            The objective there.
        nit : int
            The run's iterations (0 for a single batch).
        """
        run = self.runs[-1]
        run.update(x=np.array(x, dtype=float), fun=float(fun), nit=int(nit))

    # ------------------------------------------------------------------ evaluation
    def one(self, x, prefetch=()) -> float:
        """The objective at one point; ``prefetch`` points (the ones the
        algorithm may ask for next) are computed alongside on idle workers
        but neither counted nor recorded until asked for.

        Parameters
        ----------
        x : array_like
            The point, shape ``(n,)``, inside the box.
        prefetch : array_like, optional
            Points of shape ``(k, n)`` to compute ahead; at most :attr:`spare_workers`
            of them are used, each clipped onto the box.
        """
        return float(self.batch(np.asarray(x)[None, :], prefetch=prefetch)[0])

    def batch(self, points, prefetch=()) -> np.ndarray:
        """The objective at every row of ``points``, in order.

        Parameters
        ----------
        points : array_like
            Shape ``(m, n)`` (one point of shape ``(n,)`` is taken as one row), every one
            inside the box (a point outside is an optimiser bug: AssertionError).
            Past the budget only the first points that fit are evaluated.
        prefetch : array_like, optional
            Points of shape ``(k, n)`` to compute ahead on idle workers, as in :meth:`one`.

        Raises
        ------
        StopOptimisation
            A stop was requested, the budget is spent, the target is reached or the
            callback returned True.
        """
        _check_stop()
        points = np.array(points, dtype=float, ndmin=2)
        outside = ~((points >= self.lower) & (points <= self.upper))  # NaN counts as outside
        if outside.any():
            raise AssertionError(f"optimiser bug: point outside the bounds: {points[outside.any(axis=1)][0]}")
        stop = None
        if self.max_evals is not None and self.nfev + len(points) >= self.max_evals:
            allowed = self.max_evals - self.nfev
            if allowed <= 0:
                raise StopOptimisation(f"evaluation budget of {self.max_evals} reached", False)
            if allowed < len(points):
                points = points[:allowed]
            stop = StopOptimisation(f"evaluation budget of {self.max_evals} reached", False)
        keys = [p.tobytes() for p in points]
        need = {k: p for k, p in zip(keys, points) if k not in self._known}
        extra = {}
        if len(prefetch) and self.spare_workers:
            for p in np.array(prefetch, dtype=float, ndmin=2)[: self.spare_workers]:
                p = np.clip(p, self.lower, self.upper)
                k = p.tobytes()
                if k not in self._known and k not in need:
                    extra[k] = p
        if need or extra:
            computed = self._compute(list(need.values()) + list(extra.values()))
            self._known.update(zip(list(need) + list(extra), computed))
        values = np.array([self._known[k] for k in keys], dtype=float)
        run_index = len(self.runs) - 1
        for p, f in zip(points, values):
            self.xs.append(p)
            self.fs.append(f)
            self.run_of_eval.append(run_index)
            if f < self.best_f:
                self.best_f, self.best_x = f, p.copy()
        if self.progress is not None:
            self.progress(self.nfev, self.best_f, run_index)
        if self.callback is not None and self.callback(self.best_x, self.best_f, self.nfev):
            raise StopOptimisation("stopped by the callback", True)
        if self.target is not None and self.best_f <= self.target:
            raise StopOptimisation(f"target objective {self.target:g} reached", True)
        if stop is not None:
            raise stop
        return values

    def _compute(self, points) -> np.ndarray:
        if self.vectorized:
            values = np.asarray(self.fun(np.array(points)), dtype=float).reshape(len(points))
        else:
            # Big batches (MNM's 2^n projections) go in chunks, so a stop
            # request is honoured within a few evaluations.
            chunk = 4 * max(1, getattr(self.executor, "workers", 1))
            values = []
            for start in range(0, len(points), chunk):
                _check_stop()
                values.extend(self.executor.map(self.fun, points[start:start + chunk]))
            values = np.array(values, dtype=float)
        self.calls += len(points)
        # A failed evaluation (NaN, a diverged simulation) ranks last.
        return np.where(np.isfinite(values), values, np.inf)
