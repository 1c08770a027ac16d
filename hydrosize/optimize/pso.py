"""Particle swarm optimisation, SPSO-2011 style (Clerc 2011, "Standard
Particle Swarm Optimisation"; Zambrano-Bigiarini, Clerc & Rojas 2013,
"Standard Particle Swarm Optimisation 2011 at CEC-2013").

The thesis's eqs. 5.6–5.7 are the generic inertia-weight update; this is
the standard that fixes its free constants: inertia ``w = 1/(2 ln 2)``,
acceleration ``c = 1/2 + ln 2`` (the constriction values), an adaptive
random topology (each particle informs itself and ``informants`` others,
redrawn after an iteration that did not improve the best), the
rotation-invariant update that samples a point in the hypersphere around
the centre of gravity of ``x``, ``x + c(p - x)`` and ``x + c(l - x)``, and
confinement at the bounds (position clipped, that velocity component
reversed and halved). The swarm is evaluated as one batch per iteration;
every random number comes from one ``numpy`` generator seeded from
``seed``, so a seed fixes the run whatever the number of workers.
Optionally (``polish``) the best point is refined by the bounded
Nelder–Mead of :mod:`hydrosize.optimize.mnm`, as scipy's
``differential_evolution`` polishes. Under an evaluation budget the swarm
stops early enough to leave :data:`POLISH_SHARE` of it to the polish, so a
budget always ends in a polished best (otherwise the budget stops the swarm
first and the polish never runs: Hartmann-6 and Levy-5 were solved 0 times
in 10 at 2 000 evaluations).
"""
from __future__ import annotations

import math

import numpy as np

from hydrosize.optimize.evaluator import Evaluator
from hydrosize.optimize.mnm import nelder_mead_bounded

__all__ = ["POLISH_SHARE", "pso"]

# Under a budget, the share of it kept for the polish.
POLISH_SHARE = 0.2


def _informants(rng, size, k):
    links = np.eye(size, dtype=bool)
    chosen = rng.integers(0, size, size=(size, k))
    # Particle j informs the k particles it drew: column j of those rows.
    links[chosen, np.arange(size)[:, None]] = True
    return links


def pso(evaluator: Evaluator, *, seed=None, swarm_size=40, max_iter=1000, informants=3,
        patience=100, ftol=1e-12, polish=True, polish_xatol=1e-9, polish_fatol=1e-12):
    """Run the swarm on ``evaluator``'s box.

    Parameters
    ----------
    evaluator : Evaluator
        The bounded, counted objective.
    seed : int, optional
        Seed of the generator; None draws one from the operating system.
    swarm_size : int
        Particles (SPSO-2011: 40).
    max_iter : int
        Iterations at most.
    informants : int
        Each particle informs this many others (SPSO-2011: 3).
    patience : int
        Stop after this many iterations without the best improving by more than ``ftol``.
    ftol : float
        Improvement that counts, in objective units.
    polish : bool
        Refine the swarm's best by a bounded Nelder–Mead at the end (under a
        budget, with :data:`POLISH_SHARE` of it kept for that).
    polish_xatol, polish_fatol : float
        Stopping rule of the polish (:func:`nelder_mead_bounded`).

    Returns
    -------
    message : str
        Why the swarm stopped.
    """
    lower, upper = evaluator.lower, evaluator.upper
    width = upper - lower
    n = lower.size
    rng = np.random.default_rng(seed)
    w = 1.0 / (2.0 * math.log(2.0))
    c = 0.5 + math.log(2.0)

    x = lower + rng.random((swarm_size, n)) * width
    x = np.clip(x, lower, upper)
    v = (lower - x) + rng.random((swarm_size, n)) * width
    evaluator.begin_run(x[0], "swarm")
    fx = evaluator.batch(x)
    best_p, best_f = x.copy(), fx.copy()
    links = _informants(rng, swarm_size, informants)
    record = best_f.min()
    stale = 0
    message = f"iteration limit of {max_iter} reached"
    nit = 0
    reserve = int(np.ceil(POLISH_SHARE * evaluator.max_evals)) if polish and evaluator.max_evals else 0
    for nit in range(1, max_iter + 1):
        if reserve and evaluator.max_evals - evaluator.nfev - swarm_size < reserve:
            message = (f"swarm stopped after {evaluator.nfev} evaluations to leave {reserve} of the budget "
                       f"to its polish")
            nit -= 1
            break
        # Best informant of every particle.
        scores = np.where(links, best_f[None, :], np.inf)
        local = best_p[np.argmin(scores, axis=1)]
        is_self = np.argmin(scores, axis=1) == np.arange(swarm_size)
        towards_p = x + c * (best_p - x)
        towards_l = x + c * (local - x)
        centre = np.where(is_self[:, None], (x + towards_p) / 2.0, (x + towards_p + towards_l) / 3.0)
        radius = np.linalg.norm(centre - x, axis=1)
        direction = rng.standard_normal((swarm_size, n))
        direction /= np.maximum(np.linalg.norm(direction, axis=1), 1e-300)[:, None]
        spread = radius * rng.random(swarm_size) ** (1.0 / n)
        sampled = centre + direction * spread[:, None]
        v = w * v + sampled - x
        x = x + v
        low, high = x < lower, x > upper
        x = np.clip(x, lower, upper)
        v = np.where(low | high, -0.5 * v, v)
        fx = evaluator.batch(x)
        improved = fx < best_f
        best_p[improved], best_f[improved] = x[improved], fx[improved]
        new_record = best_f.min()
        if new_record < record - ftol:
            stale = 0
        else:
            stale += 1
            links = _informants(rng, swarm_size, informants)
        record = min(record, new_record)
        if stale >= patience:
            message = f"no improvement over {patience} iterations"
            break
    leader = int(np.argmin(best_f))
    evaluator.end_run(best_p[leader], best_f[leader], nit)
    if polish:
        start = best_p[leader]
        steps = width / 20.0
        centre_box = 0.5 * (lower + upper)
        simplex = np.tile(start, (n + 1, 1))
        simplex[1:] += np.diag(np.where(start > centre_box, -steps, steps))
        simplex = np.clip(simplex, lower, upper)
        evaluator.begin_run(start, "polish")
        # Under a budget the polish may use all that is left (its default cap is 200 n).
        left = evaluator.max_evals - evaluator.nfev if evaluator.max_evals else None
        xp, fp, it = nelder_mead_bounded(evaluator, simplex, xatol=polish_xatol, fatol=polish_fatol,
                                         max_local_evals=left)
        evaluator.end_run(xp, fp, it)
        message += "; polished by bounded Nelder-Mead"
    return message
