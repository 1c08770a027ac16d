"""``minimize``: one entry point for MNM, PSO and CMA-ES on any Python function."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from hydrosize.executors import ensure_picklable, make_executor
from hydrosize.optimize.evaluator import Evaluator, StopOptimisation, clear_stop
from hydrosize.optimize.cmaes import cmaes
from hydrosize.optimize.mnm import mnm
from hydrosize.optimize.pso import pso

__all__ = ["METHODS", "minimize", "OptimizeResult", "RunRecord"]

#: The methods, name -> ``method(evaluator, seed=..., **options) -> message``: the one table
#: ``minimize`` dispatches on. The spec's ``optimize.method`` takes these names and its options
#: section of the same name (:data:`hydrosize.specs.optimize.METHOD_OPTIONS`; a test holds the two
#: tables to one another).
METHODS = {"mnm": mnm, "pso": pso, "cmaes": cmaes}


@dataclass
class RunRecord:
    """One stage of an optimisation: a local Nelder–Mead run, a projection
    or line batch (MNM), the swarm or its polish (PSO), the BIPOP run (CMA-ES).

    ``history`` is the objective of each of the stage's evaluations, in
    order; ``first_eval`` its index in the whole run's history.

    Attributes
    ----------
    kind : str
        ``nelder-mead``, ``projection``, ``line``, ``swarm``, ``polish`` or ``cmaes``.
    start : ndarray
        Where the stage started.
    x : ndarray
        Its best point.
    fun : float
        Its best objective.
    nit : int
        Its iterations.
    first_eval : int
        The index of its first evaluation in the run's history.
    history : ndarray
        Its evaluations' objectives, in order.
    """

    kind: str
    start: np.ndarray
    x: np.ndarray
    fun: float
    nit: int
    first_eval: int
    history: np.ndarray

    @property
    def nfev(self) -> int:
        """Evaluations in this stage."""
        return int(self.history.size)


@dataclass
class OptimizeResult:
    """What :func:`minimize` found, and how.

    ``x``/``fun`` are the best point evaluated; ``history_x``/``history_f``
    every evaluation in order (``history_run`` the index of its stage in
    ``runs``). ``incomplete`` is True when the run was interrupted; pass the
    result as ``resume=`` to carry on.

    Attributes
    ----------
    x : ndarray
        The best point evaluated.
    fun : float
        Its objective.
    nfev : int
        Evaluations made.
    nit : int
        Iterations, over every stage.
    success : bool
        The method stopped by its own criterion (not the budget or a stop).
    message : str
        Why it stopped.
    method : str
        ``mnm``, ``pso`` or ``cmaes``.
    runs : list of RunRecord
        Its stages, in order.
    history_x, history_f : ndarray
        Every evaluation's point and objective, in order.
    history_run : ndarray of int
        Each evaluation's stage, an index into ``runs``.
    incomplete : bool
        Interrupted: resume it with ``resume=``.
    wall_time_s : float
        Wall time, s.
    ncalls : int
        Calls of the objective (a vectorized one takes a batch per call).
    """

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    success: bool
    message: str
    method: str
    runs: list = field(default_factory=list)
    history_x: np.ndarray = None
    history_f: np.ndarray = None
    history_run: np.ndarray = None
    incomplete: bool = False
    wall_time_s: float = float("nan")
    ncalls: int = 0

    @property
    def local_runs(self) -> list:
        """The stages that are searches (MNM's restarts, PSO's swarm and polish, CMA-ES's run)."""
        return [run for run in self.runs if run.kind not in ("projection", "line")]


def _as_bounds(bounds):
    if hasattr(bounds, "lb") and hasattr(bounds, "ub"):  # scipy.optimize.Bounds
        lower, upper = np.asarray(bounds.lb, float), np.asarray(bounds.ub, float)
    else:
        pairs = np.asarray(bounds, dtype=float)
        if pairs.ndim != 2 or pairs.shape[1] != 2:
            raise ValueError("bounds must be a sequence of (lower, upper) pairs")
        lower, upper = pairs[:, 0], pairs[:, 1]
    if not (np.isfinite(lower).all() and np.isfinite(upper).all()):
        raise ValueError("bounds must be finite")
    if np.any(upper <= lower):
        i = int(np.argmax(upper <= lower))
        raise ValueError(f"bounds[{i}]: upper {upper[i]:g} must exceed lower {lower[i]:g}")
    return lower, upper


def minimize(fun, bounds, method="mnm", seed=None, max_evals=None, workers=1, callback=None, *,
             vectorized=False, target=None, resume=None, progress=None, **options) -> OptimizeResult:
    """Minimise ``fun`` over a box by MNM, PSO or CMA-ES.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> float`` with ``x`` of shape ``(n,)``. A NaN or infinite
        value ranks last. With ``workers > 1`` it must be picklable (defined at
        module level: not a lambda); one that is not is a ValueError before
        any evaluation.
    bounds : sequence of (lower, upper) pairs, or scipy.optimize.Bounds
        The box; no evaluation ever falls outside it.
    method : {"mnm", "pso", "cmaes"}
        :func:`hydrosize.optimize.mnm.mnm` (seeded covering restarts; its
        ``restarts="thesis"`` rule is deterministic),
        :func:`hydrosize.optimize.pso.pso` (seeded) or
        :func:`hydrosize.optimize.cmaes.cmaes` (BIPOP-CMA-ES, seeded).
    seed : int, optional
        Seed of MNM's covering restarts (None: 0) and of PSO's and CMA-ES's generators;
        distinct seeds give distinct runs, and the caller's NumPy global
        generator is left as it was.
    max_evals : int, optional
        Evaluation budget.
    workers : int
        Processes for batches of evaluations (-1: every core). The result
        does not depend on it.
    callback : callable, optional
        ``callback(x_best, f_best, nfev)`` after every batch; return True to stop.
    vectorized : bool
        ``fun`` takes a batch ``(m, n)`` and returns ``(m,)``; evaluated in this process.
    target : float, optional
        Stop as soon as a value at or below it is found.
    resume : OptimizeResult, optional
        An interrupted run of the same problem and settings: its evaluations
        are replayed, not recomputed, and the run carries on to the answer an
        uninterrupted run gives.
    progress : callable, optional
        ``progress(nfev, f_best, stage_index)`` after every batch.
    **options
        Method settings: MNM ``restarts``, ``beta_b``, ``max_restarts``, ``xatol``,
        ``fatol``, ``max_local_evals``, ``adaptive``; PSO ``swarm_size``,
        ``max_iter``, ``informants``, ``patience``, ``ftol``, ``polish``;
        CMA-ES ``sigma0``, ``restarts``, ``bipop``, ``popsize_factor``, ``max_iter``.

    Returns
    -------
    OptimizeResult

    Examples
    --------
    >>> from hydrosize.optimize import minimize
    >>> r = minimize(lambda x: (x[0] - 0.3) ** 2 + (x[1] + 1) ** 2, [(-2, 1), (-3, 2)])
    >>> bool(abs(r.x[0] - 0.3) < 1e-4 and abs(r.x[1] + 1) < 1e-4)
    True
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)} (got {method!r})")
    if max_evals is not None and max_evals < 1:
        raise ValueError("max_evals must be at least 1")
    lower, upper = _as_bounds(bounds)
    replay = None
    if resume is not None:
        replay = {np.asarray(x, float).tobytes(): float(f) for x, f in zip(resume.history_x, resume.history_f)}
    executor = make_executor(workers)
    if executor.workers > 1 and not vectorized:
        try:
            ensure_picklable(fun, "the objective")
        except ValueError:
            executor.close()
            raise
    evaluator = Evaluator(fun, lower, upper, executor, vectorized=vectorized, max_evals=max_evals,
                          target=target, callback=callback, replay=replay, progress=progress)
    started = time.perf_counter()
    incomplete, success = False, True
    try:
        message = METHODS[method](evaluator, seed=seed, **options)
    except StopOptimisation as stop:
        message, success, incomplete = stop.reason, stop.success, stop.incomplete
    except KeyboardInterrupt:  # Ctrl-C in a notebook: keep what was found
        message, success, incomplete = "interrupted", False, True
    finally:
        clear_stop()
        executor.close()
    return _result(evaluator, method, message, success, incomplete, time.perf_counter() - started)


def _result(evaluator, method, message, success, incomplete, wall_time_s) -> OptimizeResult:
    fs = np.array(evaluator.fs, dtype=float)
    n = evaluator.lower.size
    xs = np.array(evaluator.xs, dtype=float).reshape(-1, n)
    runs = []
    for index, run in enumerate(evaluator.runs):
        last = evaluator.runs[index + 1]["first_eval"] if index + 1 < len(evaluator.runs) else fs.size
        history = fs[run["first_eval"]:last]
        x = run["x"]
        fun = run["fun"]
        if x is None:  # the stage was cut short: its best so far
            if history.size:
                k = int(np.argmin(history))
                x, fun = xs[run["first_eval"] + k], float(history[k])
            else:
                x = run["start"]
        runs.append(RunRecord(kind=run["kind"], start=run["start"], x=x, fun=fun, nit=run["nit"],
                              first_eval=run["first_eval"], history=history))
    best_x = evaluator.best_x if evaluator.best_x is not None else 0.5 * (evaluator.lower + evaluator.upper)
    return OptimizeResult(
        x=np.array(best_x), fun=float(evaluator.best_f), nfev=evaluator.nfev,
        nit=sum(run.nit for run in runs), success=success, message=message, method=method, runs=runs,
        history_x=xs, history_f=fs, history_run=np.array(evaluator.run_of_eval, dtype=int),
        incomplete=incomplete, wall_time_s=wall_time_s, ncalls=evaluator.calls)
