"""BIPOP-CMA-ES (Hansen 2009, "Benchmarking a BI-population CMA-ES on the
BBOB-2009 function testbed") through the ``cma`` package, on the same
bounded, counted, batched evaluator as MNM and PSO.

On the configuration 1 10-parameter sizing problem it reached within 1 % of
the best value any method found in 468 evaluations, where MNM and PSO had
not after 2 000 (docs/benchmarks.md), so it is offered as a method. The
search runs on the unit box (the bounds scaled to [0, 1]); ``cma`` keeps
its samples feasible (its boundary transform), and every point is clipped
onto the box before it is evaluated.
"""
from __future__ import annotations

import numpy as np

from hydrosize.optimize.evaluator import Evaluator

__all__ = ["BUDGET_RESTARTS", "DEFAULT_RESTARTS", "cma_seed", "cmaes"]


def cma_seed(seed: int) -> int:
    """``cma``'s seed for ``seed``: distinct for distinct seeds in -(2^31 - 128)..2^31 - 1,
    never 0 (which ``cma`` takes as "draw one"), and with room below 2^32 for the one
    ``cma`` adds at each restart.

    Parameters
    ----------
    seed : int
        The caller's seed (taken through ``int``); distinct seeds in the range above
        give distinct ``cma`` seeds.

    Examples
    --------
    >>> cma_seed(0), cma_seed(3), cma_seed(-3)
    (1, 4, 2147483714)
    """
    seed = int(seed)
    return seed % 2**31 + 1 if seed >= 0 else 2**31 + 64 + (-seed - 1) % (2**31 - 128)


# Restarts without a budget; with one, BIPOP restarts until it is spent.
DEFAULT_RESTARTS = 9
BUDGET_RESTARTS = 1000


def cmaes(evaluator: Evaluator, *, seed=None, sigma0=0.25, restarts=None, bipop=True, popsize_factor=2.0,
          max_iter=None):
    """Run BIPOP-CMA-ES on ``evaluator``'s box from its centre.

    Parameters
    ----------
    evaluator : Evaluator
        The bounded, counted objective.
    seed : int, optional
        Seed (:func:`cma_seed` maps it to ``cma``'s, whose 0 means "draw one");
        None lets ``cma`` draw one.
    sigma0 : float
        Initial step size as a fraction of the box.
    restarts : int, optional
        Restarts with changing population sizes; default :data:`DEFAULT_RESTARTS`
        without a budget, and until the budget is spent with one.
    bipop : bool
        BIPOP's two restart regimes (large and small populations).
    popsize_factor : float
        The first population as a multiple of ``cma``'s default ``4 + 3 ln n``.
        Twice it solves Rastrigin-4 8/10 at 10 000 evaluations (3/10 with the
        default) and keeps Michalewicz-5 at 8/10 (``benchmarks/bench_global.py``).
    max_iter : int, optional
        Iterations at most per run.

    Returns
    -------
    message : str
        Why the search stopped.
    """
    import cma

    lower, upper = evaluator.lower, evaluator.upper
    width = upper - lower

    def batch(unit_points):
        points = lower + np.clip(np.asarray(unit_points, dtype=float), 0.0, 1.0) * width
        return list(evaluator.batch(np.clip(points, lower, upper)))

    if restarts is None:
        restarts = DEFAULT_RESTARTS if evaluator.max_evals is None else BUDGET_RESTARTS
    n = lower.size
    options = {"bounds": [0.0, 1.0], "verbose": -9,
               "popsize": max(2, int(round(popsize_factor * (4 + int(3 * np.log(n))))))}
    if seed is not None:
        options["seed"] = cma_seed(seed)
    if max_iter:
        options["maxiter"] = max_iter
    evaluator.begin_run(lower + 0.5 * width, "cma-es")
    # cma draws from (and seeds) NumPy's global generator: give the caller's back as it was.
    state = np.random.get_state()
    try:
        _, es = cma.fmin2(None, np.full(lower.size, 0.5), sigma0, options=options, restarts=restarts,
                          bipop=bipop, parallel_objective=batch)
    finally:
        np.random.set_state(state)
    best = np.asarray(es.result.xbest if es.result.xbest is not None else np.full(lower.size, 0.5))
    evaluator.end_run(lower + np.clip(best, 0, 1) * width, es.result.fbest, es.result.iterations)
    return "CMA-ES stopped: " + ", ".join(f"{k}" for k in es.stop()) if es.stop() else "CMA-ES finished"
