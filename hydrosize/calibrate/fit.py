"""The fit and its statistics, as pure functions of residuals and Jacobians.

The fit runs in the *unit box*: each parameter is mapped to ``z`` in [0, 1]
between its bounds, through log10 of the value (scale ``log``) or the value
itself (``linear``), so every direction of the trust region has the same
size and a Sobol sample (the global first pass) covers the box evenly. The residual
vector stacks, over every record and channel, ``scale * (simulated -
measured)`` (``scale`` = 1/noise or the weight). At the optimum

    s^2 = r.r / (n - p),      C_z = s^2 (J^T J)^-1,      C = D C_z D,

with ``D = diag(dvalue/dz)`` (the delta method); 95 % intervals are
``z +/- t_{0.975, n-p} sigma_z`` mapped back through the scale (so a log
parameter's interval stays positive and is symmetric in log).

>>> import numpy as np
>>> space = FitSpace(("a",), np.array([1e-3]), np.array([1e-1]), np.array([True]))
>>> float(space.from_unit(space.to_unit(np.array([1e-2])))[0])
0.01
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["AT_BOUND", "FAST", "IMPROVEMENT", "INSENSITIVE", "JACOBIAN_STEP", "LAG1_LIMIT", "least_squares_from", "LOAD_SENSITIVE",
           "PRESSURE_SENSITIVE", "PROFILE_BISECTIONS", "PROFILE_DOUBLINGS", "PROFILE_FLAT", "Profile", "profile_intervals",
           "S2_TOLERANCE", "sobol_points", "STATISTICS_STEP", "best_of_starts", "central_jacobian",
           "channel_metrics", "distinct_starts", "FitSpace", "START_SEPARATION", "flags", "ModelVerdict", "model_verdict", "Statistics",
           "statistics"]

# A column of the Jacobian below this fraction of the largest one: the
# parameter does not move the residuals (the records cannot see it).
INSENSITIVE = 1e-9
# Half-span of the Jacobian's central differences in the unit box. The
# circuit's residuals are rough on small scales (the POCV law switches between
# its pilot and check modes with a jump, eqs. 3.9-3.10, so a valve opens a step
# earlier or later): on the default circuit difference quotients scatter at
# spans of 1e-5..1e-4. Spans of 1e-3 came closest to the hidden values on the
# synthetic rig of tests/test_calibrate.py (1e-2 and 3e-3 stalled further away).
JACOBIAN_STEP = 1e-3
# Half-span of the Jacobian the statistics use. At 1e-3 the difference quotients
# also see the small jumps of the valves' mode switches, and on configuration 2's
# synthetic rig the 95 % interval of the bulk modulus held the hidden value in 14
# of 20 noise seeds; at 1e-2 (the secant over the cost's trend) in 8 of 9 where
# 1e-3 held it in 4 of those 9 (benchmarks/bench_calibrate.py, docs/benchmarks.md).
STATISTICS_STEP = 1e-2
# An estimate this close to a bound (in the unit box) sits on it.
AT_BOUND = 1e-4
# The fit improved on the start when its cost fell by more than this fraction.
IMPROVEMENT = 1e-6
#: The model fits when s^2 is within its chi-square range (99.9 %) or at most this, whichever is larger:
#: the records' noise levels are an engineer's estimates, and a right model fitted to synthetic records
#: with the exact noise gives 1.2-1.3 (its residuals where valves switch are not only noise).
S2_TOLERANCE = 2.0
#: A channel's residual is structure the noise does not explain when its lag-1 autocorrelation is above
#: this (white noise: |lag-1| ~ 1/sqrt(n); a right model on synthetic records: at most 0.05; a model one
#: load parameter off: 0.3-1.0).
LAG1_LIMIT = 0.5


@dataclass(frozen=True)
class FitSpace:
    """The map between parameter values and the unit box of the fit.

    Attributes
    ----------
    names : tuple of str
        Dotted circuit paths of the fitted parameters.
    lower, upper : ndarray
        Bounds, in each parameter's unit.
    log : ndarray of bool
        True where the fit space is log10 of the value.
    """

    names: tuple
    lower: np.ndarray
    upper: np.ndarray
    log: np.ndarray

    def _ends(self):
        low = np.where(self.log, np.log10(np.where(self.log, self.lower, 1.0)), self.lower)
        high = np.where(self.log, np.log10(np.where(self.log, self.upper, 1.0)), self.upper)
        return low, high

    def to_unit(self, values) -> np.ndarray:
        """Parameter values -> the unit box (``z`` in [0, 1] inside the bounds).

        Parameters
        ----------
        values : array_like, shape (p,)
            One value per parameter of :attr:`names`, each in its own unit.
        """
        values = np.asarray(values, dtype=float)
        low, high = self._ends()
        transformed = np.where(self.log, np.log10(np.where(self.log, np.abs(values), 1.0)), values)
        return (transformed - low) / (high - low)

    def from_unit(self, z) -> np.ndarray:
        """The unit box -> parameter values (extrapolating outside [0, 1]).

        Parameters
        ----------
        z : array_like, shape (p,) or (k, p)
            Point(s) in the unit box, one coordinate per parameter.
        """
        low, high = self._ends()
        transformed = low + np.asarray(z, dtype=float) * (high - low)
        return np.where(self.log, 10.0 ** np.where(self.log, transformed, 0.0), transformed)

    def derivative(self, z) -> np.ndarray:
        """d value / d z at ``z``, per parameter (unit per unit box).

        Parameters
        ----------
        z : array_like, shape (p,)
            Point in the unit box.
        """
        low, high = self._ends()
        values = self.from_unit(z)
        return np.where(self.log, values * np.log(10.0) * (high - low), high - low)


#: Starts of the local fits are at least this far apart in the unit box (else they find the same minimum).
START_SEPARATION = 0.1


def distinct_starts(first, ranked, n_starts: int) -> np.ndarray:
    """``first``, then the earliest points of ``ranked`` at least :data:`START_SEPARATION` from every
    start chosen before, ``n_starts`` in all (fewer if ``ranked`` runs out).

    Parameters
    ----------
    first : ndarray, shape (p,)
        The first start (the case's own values, in the unit box).
    ranked : ndarray, shape (k, p)
        Candidates, best first (the global pass's points by cost).
    n_starts : int
        Starts wanted.

    >>> distinct_starts(np.array([0.5]), np.array([[0.52], [0.9], [0.95], [0.1]]), 3).ravel().tolist()
    [0.5, 0.9, 0.1]
    """
    chosen = [np.asarray(first, dtype=float)]
    for point in np.atleast_2d(ranked):
        if len(chosen) >= n_starts:
            break
        if min(np.linalg.norm(point - c) for c in chosen) >= START_SEPARATION:
            chosen.append(point)
    return np.vstack(chosen)


def central_jacobian(evaluate_many, z, step: float = JACOBIAN_STEP) -> np.ndarray:
    """The Jacobian of the residuals at ``z`` by central differences, all points in one batch.

    Parameters
    ----------
    evaluate_many : callable
        ``evaluate_many(points) -> residuals`` for an array of points (k, p),
        giving an array (k, n).
    z : ndarray
        The point, in the unit box.
    step : float
        Half the difference's span in the unit box; one-sided where the box ends.

    Returns
    -------
    ndarray
        Shape (n, p).
    """
    z = np.asarray(z, dtype=float)
    eye = np.eye(z.size)
    plus = np.minimum(z + step, 1.0)
    minus = np.maximum(z - step, 0.0)
    points = np.vstack([z + eye * (plus - z), z + eye * (minus - z)])
    r = np.asarray(evaluate_many(points))
    return (r[:z.size] - r[z.size:]).T / (plus - minus)


def best_of_starts(fun, jac, starts, max_nfev: int, on_evaluation=None) -> tuple:
    """Trust-region reflective least squares in the unit box from each start; the best.

    Parameters
    ----------
    fun, jac : callable
        Residuals (n,) and their Jacobian (n, p) at a point of the unit box.
    starts : ndarray
        Start points, shape (k, p).
    max_nfev : int
        Residual evaluations per start at most.
    on_evaluation : callable, optional
        ``on_evaluation(start_index)`` before each start (progress).

    Returns
    -------
    (best, runs)
        The best :class:`scipy.optimize.OptimizeResult` (least cost) and every start's, in order.
    """
    runs = []
    for index, start in enumerate(np.atleast_2d(starts)):
        if on_evaluation is not None:
            on_evaluation(index)
        runs.append(least_squares_from(fun, jac, start, max_nfev))
    best = min(runs, key=lambda run: run.cost)
    return best, runs


def least_squares_from(fun, jac, start, max_nfev: int):
    """Trust-region reflective least squares in the unit box from ``start`` (clipped into it).

    Parameters
    ----------
    fun, jac : callable
        Residuals (n,) and their Jacobian (n, p) at a point of the unit box.
    start : ndarray
        The start point, shape (p,).
    max_nfev : int
        Residual evaluations at most.

    Returns
    -------
    scipy.optimize.OptimizeResult
    """
    from scipy.optimize import least_squares

    return least_squares(fun, np.clip(start, 0.0, 1.0), jac=jac, bounds=(0.0, 1.0), method="trf", max_nfev=max_nfev)


def sobol_points(n_points: int, n_parameters: int, seed: int) -> np.ndarray:
    """A scrambled Sobol sample of the unit box (the global first pass), shape (m, n_parameters),
    ``m`` the power of two at or above ``n_points`` (a Sobol sample is balanced at powers of two).

    Parameters
    ----------
    n_points : int
        Points wanted at least; zero or fewer gives an empty (0, n_parameters) array.
    n_parameters : int
        Dimension of the unit box.
    seed : int
        Seed of the scrambling (the same seed, the same points).

    >>> sobol_points(5, 2, 0).shape
    (8, 2)
    """
    from scipy.stats import qmc

    if n_points <= 0:
        return np.zeros((0, n_parameters))
    return qmc.Sobol(d=n_parameters, scramble=True, seed=seed).random_base2(int(np.ceil(np.log2(n_points))))


@dataclass
class Statistics:
    """The linearised statistics of an estimate.

    Attributes
    ----------
    s2 : float
        Residual variance r.r/(n - p) of the weighted residuals (about 1 when
        the channels' noise levels are right).
    dof : int
        Degrees of freedom n - p.
    std : ndarray
        Standard deviation of each estimate, its unit (inf: the records do not see it).
    interval_low, interval_high : ndarray
        95 % interval, its unit (NaN: the records do not see it).
    covariance : ndarray
        (p, p) in the parameters' units (NaN rows for unseen parameters).
    correlation : ndarray
        (p, p), -1 to 1 (NaN rows for unseen parameters).
    sensitive : ndarray of bool
        False for a parameter that does not move the residuals.
    robust_ratio : ndarray
        Per parameter, the block-robust standard deviation over the one from ``s^2 (J^T J)^-1``
        (1 without blocks; above 1 where the residuals are correlated within blocks). The
        larger of the two is used.
    sigma_z : ndarray
        Standard deviation in the unit box (the larger of the two; inf where unseen).
    t_quantile : float
        Student's t of the intervals' confidence and the degrees of freedom used.
    """

    s2: float
    dof: int
    std: np.ndarray
    interval_low: np.ndarray
    interval_high: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    sensitive: np.ndarray
    robust_ratio: np.ndarray = None
    sigma_z: np.ndarray = None
    t_quantile: float = float("nan")


def statistics(jacobian, residuals, z, space: FitSpace, confidence: float = 0.95, nuisance: int = 0,
               blocks=None) -> Statistics:
    """Covariance, intervals and correlations of the estimate at ``z``.

    With ``blocks`` each standard deviation is the larger of the classic one,
    ``s^2 (J^T J)^-1``, and the block-robust (sandwich) one,
    ``(J^T J)^-1 [G/(G-1) sum_b g_b g_b^T] (J^T J)^-1`` with ``g_b = J_b^T r_b``
    summed over each block ``b`` of ``G``: residuals correlated inside a block
    (a valve's switching shows in every channel at once, and for a while)
    widen it, white residuals leave the classic one. The correlations are the
    classic ones, and the intervals use Student's t with the smaller of
    n - p - nuisance and G - 1 degrees of freedom.

    Parameters
    ----------
    jacobian : ndarray
        (n, p) Jacobian of the weighted residuals in the unit box.
    residuals : ndarray
        (n,) weighted residuals at the estimate.
    z : ndarray
        The estimate in the unit box.
    space : FitSpace
    confidence : float
        Of the intervals (Student's t with n - p - nuisance degrees of freedom).
    nuisance : int
        Constants already removed from the residuals (each costs a degree of freedom).
    blocks : ndarray of int, optional
        (n,) block of each residual (:meth:`hydrosize.calibrate.model.RecordModel.blocks`); None: the
        classic covariance only.

    Returns
    -------
    Statistics
    """
    from scipy.stats import t as student

    J = np.asarray(jacobian, dtype=float)
    n, p = J.shape
    dof = max(n - p - nuisance, 1)
    s2 = float(residuals @ residuals) / dof
    norms = np.linalg.norm(J, axis=0)
    sensitive = norms > INSENSITIVE * max(norms.max(), np.finfo(float).tiny)
    cov_z = np.full((p, p), np.nan)
    ratio = np.ones(p)
    t_dof = dof
    seen = np.flatnonzero(sensitive)
    if seen.size:
        # Scale the columns so the inverse is as well conditioned as the problem allows.
        Js = J[:, seen] / norms[seen]
        bread = np.linalg.pinv(Js.T @ Js)
        classic = s2 * bread
        if blocks is not None:
            labels, index = np.unique(np.asarray(blocks), return_inverse=True)
            g = np.zeros((labels.size, seen.size))
            np.add.at(g, index, Js * np.asarray(residuals, dtype=float)[:, None])
            groups = labels.size
            meat = g.T @ g * groups / max(groups - 1, 1)
            robust = bread @ meat @ bread
            ratio[seen] = np.maximum(np.sqrt(np.abs(np.diag(robust)) / np.diag(classic)), 1.0)
            t_dof = max(min(dof, groups - 1), 1)
        cov_z[np.ix_(seen, seen)] = classic * np.outer(ratio[seen], ratio[seen]) / np.outer(norms[seen], norms[seen])
    sigma_z = np.sqrt(np.where(sensitive, np.diag(cov_z), np.inf))
    t_quantile = float(student.ppf(0.5 + confidence / 2, t_dof))
    half = t_quantile * sigma_z
    with np.errstate(over="ignore"):  # an interval far beyond the box: inf, and flagged as wide
        low = np.where(sensitive, space.from_unit(z - np.where(sensitive, half, 0.0)), np.nan)
        high = np.where(sensitive, space.from_unit(z + np.where(sensitive, half, 0.0)), np.nan)
    d = space.derivative(z)
    covariance = cov_z * np.outer(d, d)
    scale = np.sqrt(np.diag(cov_z))
    with np.errstate(invalid="ignore", divide="ignore"):
        correlation = np.clip(cov_z / np.outer(scale, scale), -1.0, 1.0)
    std = np.where(sensitive, np.sqrt(np.abs(np.diag(covariance))), np.inf)
    return Statistics(s2=s2, dof=dof, std=std, interval_low=low, interval_high=high, covariance=covariance,
                      correlation=correlation, sensitive=sensitive, robust_ratio=ratio, sigma_z=sigma_z,
                      t_quantile=t_quantile)


@dataclass
class Profile:
    """The intervals checked against the cost itself (:func:`profile_intervals`).

    Attributes
    ----------
    interval_low, interval_high : ndarray
        95 % interval, each parameter's unit: the Jacobian's where the cost rose as its quadratic
        model says, else the profile's.
    method : tuple of str
        Per parameter: ``"jacobian"``, ``"profile"`` (the cost is flatter than quadratic on a side,
        and that side is where the profile reaches the threshold) or ``""`` (unseen).
    rise_ratio : ndarray
        (p, 2) the cost's rise at the Jacobian's lower and upper endpoint over the rise the quadratic
        model predicts there (1 for a quadratic cost; NaN unseen).
    evaluations : int
        Points of the unit box evaluated.
    """

    interval_low: np.ndarray
    interval_high: np.ndarray
    method: tuple
    rise_ratio: np.ndarray
    evaluations: int


#: A side of an interval is the profile's where the cost rose less than this fraction of the quadratic
#: model's prediction at the Jacobian's endpoint (the cost is flatter there than the Jacobian says).
PROFILE_FLAT = 0.5
#: Doublings of a flat side's span looking for the threshold, then bisections of the bracket.
PROFILE_DOUBLINGS, PROFILE_BISECTIONS = 4, 3


def profile_intervals(cost_many, z, cost: float, stats: Statistics, space: FitSpace) -> Profile:
    """Check each interval against the cost: the profile along the linearised path where it is flatter.

    For each parameter ``k`` and side, the point at the interval's end moves the
    other parameters along ``d_j = rho_jk sigma_j / sigma_k`` (where the
    quadratic model says they re-optimise) and the cost there is compared with
    the rise the quadratic model predicts, ``s^2 t^2 r_k^2 / 2`` (``r_k`` the
    block-robust ratio). Where the cost rose less than :data:`PROFILE_FLAT` of
    that, the side's end is moved out (doubling, then bisecting) to where the
    cost reaches the threshold: the profile likelihood's interval along the path,
    which the quadratic model underestimates on a plateau or over a valve's jump.
    A side that rose more is kept (a steeper cost makes the Jacobian's interval
    conservative). The other parameters are not re-fitted, so the profile is an
    upper bound of the true one.

    Parameters
    ----------
    cost_many : callable
        ``cost_many(points) -> costs``: half the sum of squared residuals at each point (k, p) of the
        unit box.
    z : ndarray
        The estimate in the unit box.
    cost : float
        The cost at ``z``.
    stats : Statistics
        The statistics at ``z`` (:func:`statistics`).
    space : FitSpace

    Returns
    -------
    Profile
    """
    z = np.asarray(z, dtype=float)
    p = z.size
    sigma_z, ratio = stats.sigma_z, stats.robust_ratio
    seen = [k for k in range(p) if stats.sensitive[k] and np.isfinite(sigma_z[k])]
    sigma_classic = sigma_z / ratio
    correlation = np.nan_to_num(stats.correlation)
    finite = np.where(np.isfinite(sigma_classic), sigma_classic, 0.0)   # an unseen parameter does not move
    direction = {k: correlation[:, k] * finite / finite[k] for k in seen}
    for k in seen:
        direction[k][k] = 1.0
    sides = [(k, side) for k in seen for side in (-1, 1)]
    span = {key: stats.t_quantile * sigma_z[key[0]] for key in sides}
    target = {key: 0.5 * stats.s2 * (stats.t_quantile * ratio[key[0]]) ** 2 for key in sides}
    # The span at which a side leaves the box in its own coordinate.
    edge = {(k, side): (1.0 - z[k]) if side > 0 else z[k] for k, side in sides}
    counter = [0]

    def rises(trials):
        if not trials:
            return []
        points = [np.clip(z + side * a * direction[k], 0.0, 1.0) for (k, side), a in trials]
        counter[0] += len(points)
        return list(np.asarray(cost_many(np.array(points)), dtype=float) - cost)

    rise_ratio = np.full((p, 2), np.nan)
    first = rises([(key, min(span[key], edge[key])) for key in sides])
    # Per flat side: the span and rise below the threshold, then above it (None until found).
    bracket = {}
    for key, rise in zip(sides, first):
        rise_ratio[key[0], (key[1] + 1) // 2] = rise / target[key]
        if rise < PROFILE_FLAT * target[key] and span[key] < edge[key]:
            bracket[key] = [span[key], rise, None, None]

    def settle(trials):
        for (key, a), rise in zip(trials, rises(trials)):
            if rise < target[key]:
                bracket[key][0:2] = [a, rise]
            else:
                bracket[key][2:4] = [a, rise]

    for _ in range(PROFILE_DOUBLINGS):
        settle([(key, min(2.0 * b[0], edge[key])) for key, b in bracket.items() if b[2] is None and b[0] < edge[key]])
    for _ in range(PROFILE_BISECTIONS):
        settle([(key, 0.5 * (b[0] + b[2])) for key, b in bracket.items() if b[2] is not None])
    low, high = stats.interval_low.copy(), stats.interval_high.copy()
    method = ["jacobian" if k in seen else "" for k in range(p)]
    for (k, side), (below, rise_below, above, rise_above) in bracket.items():
        end = z.copy()
        if above is None:   # the cost never reached the threshold inside the box: the interval runs to it
            end[k] = 1.0 if side > 0 else 0.0
        else:               # between the bracket's ends, where the root of the rise is (exact if quadratic)
            roots = np.sqrt(np.maximum([rise_below, target[(k, side)], rise_above], 0.0))
            fraction = (roots[1] - roots[0]) / (roots[2] - roots[0]) if roots[2] > roots[0] else 1.0
            end[k] = z[k] + side * (below + float(np.clip(fraction, 0.0, 1.0)) * (above - below))
        value = float(space.from_unit(end)[k])
        if side < 0:
            low[k] = min(low[k], value)
        else:
            high[k] = max(high[k], value)
        method[k] = "profile"
    return Profile(low, high, tuple(method), rise_ratio, counter[0])


# What each kind of parameter needs of an experiment to show, for the flags' hints.
PRESSURE_SENSITIVE = ("fluid.", "pump.leakage", "lines.volume", "actuator.dead_volume", "friction.coulomb",
                      "friction.preload", "relief.", "pocv_", "cbv_", "charge_pressure")
FAST = ("pump.time_constant", "fluid.bulk_modulus", "lines.volume", "actuator.dead_volume",
        "actuator.equivalent_mass")
LOAD_SENSITIVE = ("friction.", "actuator.equivalent_mass", "load.")


def _hint(names, has_pressure: bool, n_loads: int) -> str:
    """The experiment that would separate or sharpen ``names``, or "" if none can be named."""
    if any(name.startswith("relief.") for name in names):
        return "a record whose pressures reach the relief setting would show it"
    if any(name.startswith(("pocv_", "cbv_")) for name in names):
        return "records through every quadrant, where the valve opens and throttles, would show it"
    if not has_pressure and any(name.startswith(PRESSURE_SENSITIVE) for name in names):
        return "a pressure channel (p_A or p_B) would separate it"
    if n_loads < 2 and any(name.startswith(LOAD_SENSITIVE) for name in names):
        return "a record at another load would separate it"
    if any(name.startswith(FAST) for name in names):
        return "a faster chirp (the pump's lag and the oil's stiffness show at higher frequencies) would separate it"
    return ""


def flags(space: FitSpace, z, stats: Statistics, max_relative_interval: float, max_correlation: float,
          has_pressure: bool, n_loads: int) -> list:
    """Why each estimate is not identifiable from these records ("" where it is).

    Parameters
    ----------
    space : FitSpace
    z : ndarray
        The estimate in the unit box.
    stats : Statistics
    max_relative_interval : float
        Flag an interval wider than this times the estimate.
    max_correlation : float
        Flag |correlation| above this with another parameter (naming it).
    has_pressure : bool
        Some record measures p_A or p_B.
    n_loads : int
        Distinct loads over the records.

    Returns
    -------
    list of str
        One per parameter: its reasons joined by "; ", each with the experiment
        that would help where one can be named.
    """
    values = space.from_unit(z)
    out = []
    for k, name in enumerate(space.names):
        reasons = []
        if not stats.sensitive[k]:
            hint = _hint([name], has_pressure, n_loads)
            out.append("the records do not move it" + (f": {hint}" if hint else ""))
            continue
        if z[k] <= AT_BOUND or z[k] >= 1 - AT_BOUND:
            side = "lower" if z[k] <= AT_BOUND else "upper"
            reasons.append(f"at its {side} bound, where the interval does not hold; widen the bounds")
        width = stats.interval_high[k] - stats.interval_low[k]
        if not width <= max_relative_interval * abs(values[k]):
            hint = _hint([name], has_pressure, n_loads)
            reasons.append(f"95 % interval {width / abs(values[k]):.3g} times the estimate"
                           + (f": {hint}" if hint else ""))
        for j, other in enumerate(space.names):
            r = stats.correlation[k, j]
            if j != k and np.isfinite(r) and abs(r) > max_correlation:
                hint = _hint([name, other], has_pressure, n_loads)
                reasons.append(f"correlates {r:+.3f} with {other}" + (f": {hint}" if hint else ""))
        out.append("; ".join(reasons))
    return out


def channel_metrics(measured, simulated) -> dict:
    """How well a simulated channel follows its measurement.

    Parameters
    ----------
    measured, simulated : array_like, shape (n,)
        The channel's measured and simulated samples at the same times, in the channel's unit.

    Returns
    -------
    dict
        ``nrmse`` (RMS of the error over the measured range, -), ``tic``
        (Theil's inequality coefficient, 0 perfect, 1 worst, as identify's) and
        ``lag1`` (lag-1 autocorrelation of the error: near 0 for white
        residuals, near 1 for a model error the noise does not explain).
    """
    from hydrosize.sim.metrics import theil_inequality

    measured, simulated = np.asarray(measured, dtype=float), np.asarray(simulated, dtype=float)
    error = simulated - measured
    span = float(np.ptp(measured))
    nrmse = float(np.sqrt(np.mean(error ** 2)) / span) if span > 0 else float("nan")
    centred = error - error.mean()
    power = float(centred @ centred)
    lag1 = float(centred[1:] @ centred[:-1] / power) if power > 0 else 0.0
    return {"nrmse": nrmse, "tic": theil_inequality(measured, simulated), "lag1": lag1}


@dataclass
class ModelVerdict:
    """Whether the model explains the records (:func:`model_verdict`).

    Attributes
    ----------
    adequate : bool
        s^2 within its range and every channel's residual white enough.
    s2, s2_limit : float
        The residual variance and the most it may be.
    structured : list of tuple
        ``(record, channel, lag1)`` of each channel whose residual has structure.
    """

    adequate: bool
    s2: float
    s2_limit: float
    structured: list

    def lines(self) -> list:
        """What fails, one line each (none for an adequate model)."""
        out = []
        if self.s2 > self.s2_limit:
            out.append(f"s^2 {self.s2:.3g} is above {self.s2_limit:.3g}: the residuals are {np.sqrt(self.s2):.3g} "
                       f"times the records' noise, more than the noise explains")
        if self.structured:
            cells = ", ".join(f"{record} {channel} (lag-1 {lag1:+.2f})" for record, channel, lag1 in self.structured)
            out.append(f"residuals with structure the noise does not explain (lag-1 autocorrelation above "
                       f"{LAG1_LIMIT:g}): {cells}")
        return out


def model_verdict(s2, dof, channel_lag1) -> ModelVerdict:
    """The verdict on a fit: does the model explain the records as noise would?

    It fails when s^2 is above the larger of its chi-square range at 99.9 % and
    :data:`S2_TOLERANCE`, or when any channel's residual has a lag-1
    autocorrelation above :data:`LAG1_LIMIT`. A fit that fails has intervals that
    do not hold (they assume residuals that are white noise).

    Parameters
    ----------
    s2 : float
        The residual variance of the weighted residuals.
    dof : int
        Its degrees of freedom, n - p.
    channel_lag1 : iterable of tuple
        ``(record name, channel, lag-1 autocorrelation of its residual)``.
    """
    from scipy.stats import chi2

    limit = max(float(chi2.ppf(0.999, max(dof, 1)) / max(dof, 1)), S2_TOLERANCE)
    structured = [(record, channel, float(lag1)) for record, channel, lag1 in channel_lag1 if lag1 > LAG1_LIMIT]
    adequate = bool(np.isfinite(s2) and s2 <= limit and not structured)
    return ModelVerdict(adequate, float(s2), limit, structured)
