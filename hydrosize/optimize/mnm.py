"""MNM: a globalised, bounded Nelder–Mead with deterministic restarts.

The method of the thesis's section 5.3 (eqs. 5.8–5.14), which cites it as
its ref. [21]: the Guin-augmented Nelder–Mead (trial points are kept in the
box; Guin 1968, "Modification of the complex method of constrained
optimization", Comput. J. 10) globalised by restarts that exploit the
simple-bound search space, as in the globalised bounded Nelder–Mead family
of Luersen & Le Riche (2004, "Globalized Nelder–Mead method for
engineering optimization", Comput. Struct. 82). The thesis's reference
list is not in the source we have; the algorithm here is the thesis's
equations as printed, read as follows (see ``docs/optimize.md``):

1. First run: the simplex has vertex 0 at the box centroid ``X_c`` (or at
   ``start``, a design in hand to refine) and
   vertex ``i`` at ``X_c + beta_i e_i``, ``|beta_i| = (x_max - x_min)_i /
   beta_B``, ``beta_1`` negative and the others positive (eqs. 5.9–5.10).
2. A bounded Nelder–Mead (reflection, expansion, outside and inside
   contraction, shrink) runs to a local minimiser ``X_0``; every trial point
   is clipped onto the box.
3. ``X_0`` is projected onto ``2^n`` points, one per box vertex ``V_k``:
   ``P_k = X_c + (V_k - X_0)/2`` (eqs. 5.11–5.13: the box translated to the
   origin, halved, translated back). All lie in the box. They are evaluated
   together (a batch for the workers).
4. The next start ``P_0`` is the best projected point not already in the
   memory vector of earlier starts; its simplex opens toward the centroid:
   ``beta_i < 0`` where ``P_0`` exceeds ``X_c``, ``> 0`` elsewhere (eq. 5.14).
5. Stop at the target value, at the restart limit (``max_restarts`` local
   runs in all, the first included; the thesis used 15), when the budget is
   spent, or when every projected point is already in the memory. The
   result is the best point evaluated.

That is ``restarts="thesis"``, kept to reproduce chapter 5. On a function
with symmetric minima its restarts cycle: the projection of one minimum
starts a run that ends in its mirror image, whose projection leads back
(Styblinski–Tang in 4-D was never solved, at 2 000 or at 19 430
evaluations). The default, ``restarts="global"``, keeps rule 4 while the
projections lead to lower minima. Once a run ends at a minimum already
found, or no lower than the best, or every projection has been a start, it
explores from the best minimum so far, until the budget, the target or
``max_restarts`` stops it:

- **Line restarts.** Along one coordinate at a time (a seeded random order,
  cycled), :data:`LINE_POINTS` seeded, stratified points spanning that
  coordinate's range, the other coordinates at the best minimum, are
  evaluated as one batch; the next local run starts from the best of them
  with a small simplex (edges the box width over :data:`LINE_BETA_B`). A
  lower basin that can be reached by changing one parameter is found this
  way, which uniform restarts almost never do on functions with a lattice
  of minima (Rastrigin, Michalewicz).
- **Covering restarts.** After a whole sweep of the coordinates has not
  improved the best minimum, the next start is the point of a seeded
  candidate set farthest from every start and minimum so far (maximin in
  the box scaled to the unit cube), with the first run's simplex size.
"""
from __future__ import annotations

import itertools

import numpy as np

from hydrosize.optimize.evaluator import Evaluator

__all__ = ["COVER_CANDIDATES", "DEFAULT_RESTARTS", "LINE_BETA_B", "LINE_POINTS", "MAX_DIMENSIONS",
           "RESTART_RULES", "SAME_MINIMUM", "box_vertices", "covering_point", "initial_simplex",
           "line_points", "mnm", "nelder_mead_bounded", "project_onto_vertices"]

MAX_DIMENSIONS = 16  # 2^n projections a restart: 65 536 at n = 16


def box_vertices(lower, upper) -> np.ndarray:
    """The ``2^n`` vertices of the box, one per row (eq. 5.8).

    Parameters
    ----------
    lower, upper : array_like
        The box's bounds, shape ``(n,)``.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    corners = np.array(list(itertools.product((0, 1), repeat=lower.size)), dtype=bool)
    return np.where(corners, upper, lower)


def project_onto_vertices(x0, lower, upper) -> np.ndarray:
    """The ``2^n`` projected points ``X_c + (V_k - x0)/2`` (eqs. 5.11–5.13).

    Parameters
    ----------
    x0 : array_like
        The point projected (a local minimiser), shape ``(n,)``.
    lower, upper : array_like
        The box's bounds, shape ``(n,)``.
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    centre = 0.5 * (lower + upper)
    points = centre + 0.5 * (box_vertices(lower, upper) - np.asarray(x0, float))
    return np.clip(points, lower, upper)  # exact in real arithmetic; clip the rounding


def initial_simplex(start, lower, upper, beta_b, first_run: bool) -> np.ndarray:
    """Simplex of eqs. 5.9–5.10 (first run) or 5.9 with 5.14 (restarts).

    Parameters
    ----------
    start : array_like
        Vertex 0, shape ``(n,)``.
    lower, upper : array_like
        The box's bounds, shape ``(n,)``; the simplex is clipped onto the box.
    beta_b : float
        Simplex-size coefficient beta_B (eq. 5.10): the edges are the box width over it.
    first_run : bool
        True: ``beta_1`` negative and the others positive (eq. 5.10); False: each
        ``beta_i`` negative where ``start`` exceeds the centroid, positive elsewhere (eq. 5.14).
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    centre = 0.5 * (lower + upper)
    steps = (upper - lower) / beta_b
    if first_run:
        signs = np.ones_like(steps)
        signs[0] = -1.0
    else:
        signs = np.where(start > centre, -1.0, 1.0)
    simplex = np.tile(np.asarray(start, float), (steps.size + 1, 1))
    simplex[1:] += np.diag(signs * steps)
    return np.clip(simplex, lower, upper)


def nelder_mead_bounded(evaluator: Evaluator, simplex, values=None, *, xatol=1e-8, fatol=1e-10,
                        max_local_evals=None, adaptive=False):
    """Bounded Nelder–Mead from ``simplex`` (``(n+1, n)``), trial points clipped to the box.

    Parameters
    ----------
    evaluator : Evaluator
        Counts, bounds and batches the evaluations.
    simplex : ndarray
        The starting simplex, one vertex per row.
    values : ndarray, optional
        Objective at the vertices, if already known.
    xatol : float
        Converged when every vertex lies within ``xatol`` of the best, per
        coordinate, as a fraction of the box width ...
    fatol : float
        ... and the vertices' objective values lie within ``fatol`` of the best.
    max_local_evals : int, optional
        Evaluation cap for this run (default ``200 n``).
    adaptive : bool
        Dimension-dependent coefficients (Gao & Han 2012), better for n > 5.

    Returns
    -------
    x : ndarray
        The best vertex.
    fun : float
        Its objective.
    nit : int
        Iterations.
    """
    lower, upper = evaluator.lower, evaluator.upper
    width = upper - lower
    simplex = np.array(simplex, dtype=float)
    n = simplex.shape[1]
    if adaptive:
        alpha, gamma, rho, sigma = 1.0, 1.0 + 2.0 / n, 0.75 - 0.5 / n, 1.0 - 1.0 / n
    else:
        alpha, gamma, rho, sigma = 1.0, 2.0, 0.5, 0.5
    max_local_evals = max_local_evals or 200 * n
    first = evaluator.nfev  # the starting simplex counts towards the cap
    f = evaluator.batch(simplex) if values is None else np.array(values, dtype=float)
    nit = 0

    def clip(point):
        return np.clip(point, lower, upper)

    while True:
        order = np.argsort(f, kind="stable")
        simplex, f = simplex[order], f[order]
        spread_x = np.max(np.abs(simplex[1:] - simplex[0]) / width)
        spread_f = np.max(np.abs(f[1:] - f[0])) if np.isfinite(f).all() else np.inf
        if (spread_x <= xatol and spread_f <= fatol) or evaluator.nfev - first >= max_local_evals:
            break
        nit += 1
        centroid = simplex[:-1].mean(axis=0)
        direction = centroid - simplex[-1]
        reflected = clip(centroid + alpha * direction)
        expanded = clip(centroid + alpha * gamma * direction)
        outside = clip(centroid + alpha * rho * direction)
        inside = clip(centroid - rho * direction)
        f_reflected = evaluator.one(reflected, prefetch=(expanded, inside, outside))
        if f_reflected < f[0]:
            f_expanded = evaluator.one(expanded)
            if f_expanded < f_reflected:
                simplex[-1], f[-1] = expanded, f_expanded
            else:
                simplex[-1], f[-1] = reflected, f_reflected
            continue
        if f_reflected < f[-2]:
            simplex[-1], f[-1] = reflected, f_reflected
            continue
        if f_reflected < f[-1]:
            f_outside = evaluator.one(outside)
            if f_outside <= f_reflected:
                simplex[-1], f[-1] = outside, f_outside
                continue
        else:
            f_inside = evaluator.one(inside)
            if f_inside < f[-1]:
                simplex[-1], f[-1] = inside, f_inside
                continue
        simplex[1:] = clip(simplex[0] + sigma * (simplex[1:] - simplex[0]))
        f[1:] = evaluator.batch(simplex[1:])
    return simplex[0].copy(), float(f[0]), nit


# Two local minima closer than this (per coordinate, fraction of the box width) are the same.
SAME_MINIMUM = 1e-3
# Candidates drawn for each covering restart (times the dimension).
COVER_CANDIDATES = 64
# Line restarts: points along the coordinate, and the simplex's edges as a fraction 1/LINE_BETA_B of the box.
LINE_POINTS = 16
LINE_BETA_B = 20.0
# Local runs of the thesis's rule, or of the global one without a budget (the thesis used 15).
DEFAULT_RESTARTS = 15
RESTART_RULES = ("global", "thesis")


def covering_point(rng, visited, lower, upper, n_candidates: int) -> np.ndarray:
    """Of ``n_candidates`` uniform points of the box, the one farthest from every row of
    ``visited`` (maximin distance in the box scaled to the unit cube).

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws the candidates.
    visited : array_like
        Points to keep away from (earlier starts and minima), shape ``(m, n)``.
    lower, upper : ndarray
        The box's bounds, shape ``(n,)``.
    n_candidates : int
        How many candidates to draw.
    """
    width = upper - lower
    candidates = rng.random((n_candidates, lower.size))
    seen = (np.asarray(visited, dtype=float) - lower) / width
    distance = np.min(np.linalg.norm(candidates[:, None, :] - seen[None, :, :], axis=2), axis=1)
    return lower + candidates[int(np.argmax(distance))] * width


def line_points(rng, through, k, lower, upper, count: int) -> np.ndarray:
    """``count`` points that differ from ``through`` in coordinate ``k`` only, one drawn
    uniformly in each of ``count`` equal slices of that coordinate's range.

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws the points within their slices.
    through : array_like
        The point the line passes through (the best minimum so far), shape ``(n,)``.
    k : int
        Index of the coordinate that varies.
    lower, upper : ndarray
        The box's bounds, shape ``(n,)``.
    count : int
        How many points (and slices).
    """
    points = np.tile(np.asarray(through, dtype=float), (count, 1))
    points[:, k] = lower[k] + (np.arange(count) + rng.random(count)) / count * (upper[k] - lower[k])
    return points


def mnm(evaluator: Evaluator, *, seed=None, restarts="global", beta_b=4.0, max_restarts=None, xatol=1e-8,
        fatol=1e-10, max_local_evals=None, adaptive=False, start=None):
    """Run MNM on ``evaluator``'s box; stop as the module docstring says.

    Parameters
    ----------
    evaluator : Evaluator
        The bounded, counted objective.
    seed : int, optional
        Seed of the covering restarts (``restarts="global"``); None is 0, so a
        run is reproducible by default. The thesis's rule uses no randomness.
    restarts : {"global", "thesis"}
        How the next start is chosen (module docstring).
    beta_b : float
        Simplex-size coefficient beta_B of eq. 5.10: edges are the box width over it.
    max_restarts : int, optional
        Local runs in all, the first from the centroid included. Default
        :data:`DEFAULT_RESTARTS` for the thesis's rule or without a budget;
        none (until the budget is spent) for the global rule with one.
    xatol, fatol, max_local_evals, adaptive
        Each local run's stopping rule and coefficients (:func:`nelder_mead_bounded`).
    start : array_like, optional
        Where the first local run starts (clipped to the box); default the box's centroid.

    Returns
    -------
    message : str
        Why MNM stopped.
    """
    if restarts not in RESTART_RULES:
        raise ValueError(f"restarts must be one of {', '.join(RESTART_RULES)} (got {restarts!r})")
    lower, upper = evaluator.lower, evaluator.upper
    n = lower.size
    if n > MAX_DIMENSIONS:
        raise ValueError(f"MNM projects onto 2^n box vertices; n = {n} exceeds {MAX_DIMENSIONS}")
    if max_restarts is None:
        unlimited = restarts == "global" and evaluator.max_evals is not None
        max_restarts = None if unlimited else DEFAULT_RESTARTS
    rng = np.random.default_rng(0 if seed is None else seed)
    centre = 0.5 * (lower + upper)
    width = upper - lower
    tolerance = 1e-12 * width
    memory, minima, minima_f = [], [], []
    start = centre.copy() if start is None else np.clip(np.asarray(start, dtype=float), lower, upper)
    simplex_beta_b = beta_b
    run = 0
    exploring = False  # from the first run that revisits a minimum or finds none lower: line and covering restarts
    coordinates = []  # the line restarts' coordinates still to sweep
    best_at_sweep = np.inf  # the best minimum when the current sweep began
    while True:
        evaluator.begin_run(start, "nelder-mead")
        memory.append(start)
        simplex = initial_simplex(start, lower, upper, simplex_beta_b, first_run=run == 0)
        x0, f0, nit = nelder_mead_bounded(evaluator, simplex, xatol=xatol, fatol=fatol,
                                          max_local_evals=max_local_evals, adaptive=adaptive)
        evaluator.end_run(x0, f0, nit)
        run += 1
        if max_restarts is not None and run >= max_restarts:
            return f"restart limit of {max_restarts} local runs reached"
        revisited = any(np.all(np.abs(x0 - m) <= SAME_MINIMUM * width) for m in minima)
        improved = not minima_f or f0 < min(minima_f)
        minima.append(x0)
        minima_f.append(f0)
        start, simplex_beta_b = None, beta_b
        # The projections are followed while they lead to lower minima.
        exploring = exploring or (restarts == "global" and (revisited or not improved))
        if not exploring:
            projected = project_onto_vertices(x0, lower, upper)
            # The projections belong to the run they start.
            evaluator.begin_run(x0, "projection")
            values = evaluator.batch(projected)
            best = int(np.argmin(values))
            evaluator.end_run(projected[best], values[best], 0)
            for k in np.argsort(values, kind="stable"):
                if not any(np.all(np.abs(projected[k] - m) <= tolerance) for m in memory):
                    start = projected[k]
                    break
        if start is not None:
            continue
        if restarts == "thesis":
            return "every projected point is already a starting point"
        exploring = True
        if not coordinates:
            if min(minima_f) >= best_at_sweep:  # a whole sweep found nothing lower: look elsewhere
                best_at_sweep = np.inf
                start = covering_point(rng, memory + minima, lower, upper, COVER_CANDIDATES * n)
                continue
            best_at_sweep = min(minima_f)
            coordinates = list(rng.permutation(n))
        incumbent = minima[int(np.argmin(minima_f))]
        points = line_points(rng, incumbent, coordinates.pop(), lower, upper, LINE_POINTS)
        evaluator.begin_run(incumbent, "line")
        values = evaluator.batch(points)
        best = int(np.argmin(values))
        evaluator.end_run(points[best], values[best], 0)
        start, simplex_beta_b = points[best], LINE_BETA_B
