"""The worst case of every spec over an uncertain plant's whole parameter box.

A verdict on a family must hold for every plant in it, not for the plants
sampled. Two methods, named in the result:

``edges (exact)``
    For an *affine* family (every coefficient affine in the parameters: the
    interval families of Tables 6.1/6.2). At a frequency, each closed-loop
    function f (T, S, P S or C S) is a Moebius function of the plant's
    numerator and denominator values, so z is in f's value set iff 0 is in
    the affine image of the box {c1(z) N(q) + c2(z) D(q)}, a polygon whose
    boundary is the image of the box's edges (Fu 1990). The largest and the
    smallest |f| over a compact set lie on its boundary (the smallest is 0
    when N(jw, q) = 0 somewhere, checked from the numerator's polygon), so
    they are found on the edges, and on one edge |f(t)|^2 is a ratio of
    quadratics in t whose extremes are the roots of a quadratic: exact at
    each grid frequency. Between grid points the worst frequency is refined
    by a bounded scalar search. Robust stability: the closed-loop
    characteristic polynomials form a polytope, stable iff every edge is
    (the edge theorem, Bartlett, Hollot and Huang 1988); each edge segment is
    checked exactly for a root crossing the imaginary axis.
``search (not proven)``
    For other families (``k*a``). Every spec's margin on a dense sample of
    the box (vertices, edges, an interior grid), then a bounded local search
    over the parameters and the frequency from the worst sampled plants: the
    worst case found, not a proof. A multilinear family's stability is proven
    when every segment between two vertex polynomials is stable (the mapping
    theorem puts the family inside their convex hull); otherwise (a family
    that is not multilinear, or the hull test fails) a search for an unstable
    plant decides, and a stable verdict is marked not proven.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
from scipy import optimize

from hydrosize.lti import Zpk
from hydrosize.qft.requirements import Requirement, Tracking, numerator_of
from hydrosize.lti.uncertain import UncertainPlant

__all__ = ["EXACT", "SEARCH", "BoxEvaluator", "BoxExtremes", "Certificate", "certify", "characteristic",
           "mobius_extremes", "robust_stability", "segment_crossing", "StabilityVerdict", "WorstCase"]

EXACT = "edges (exact)"
SEARCH = "search (not proven)"


def _db(x):
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(x))


def mobius_extremes(alpha, beta, gamma, delta):
    """Largest and smallest of |alpha + beta t| / |gamma + delta t| over t in [0, 1].

    Parameters
    ----------
    alpha, beta, gamma, delta : ndarray of complex
        Broadcast together; the denominator must not vanish on [0, 1].

    Returns
    -------
    high, t_high, low, t_low : ndarray
        The extremes and where they are.
    """
    alpha, beta, gamma, delta = np.broadcast_arrays(alpha, beta, gamma, delta)
    a0, a1, a2 = np.abs(alpha) ** 2, 2 * np.real(alpha * np.conj(beta)), np.abs(beta) ** 2
    c0, c1, c2 = np.abs(gamma) ** 2, 2 * np.real(gamma * np.conj(delta)), np.abs(delta) ** 2
    # d/dt (a(t)/c(t)) = 0: a quadratic (the cubic terms cancel).
    A, B, C = a2 * c1 - a1 * c2, 2 * (a2 * c0 - a0 * c2), a1 * c0 - a0 * c1
    scale = np.abs(A) + np.abs(B) + np.abs(C)
    linear = np.abs(A) <= 1e-12 * np.where(scale > 0, scale, 1.0)
    disc = B * B - 4 * A * C
    sq = np.sqrt(np.maximum(disc, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        q = -0.5 * (B + np.copysign(sq, B))
        r1 = np.where(linear, -C / B, q / A)
        r2 = np.where(linear, np.nan, C / q)
    r1 = np.where(linear | (disc >= 0), r1, np.nan)
    r2 = np.where(disc >= 0, r2, np.nan)
    t = np.stack([np.zeros_like(a0), np.ones_like(a0), r1, r2])
    t = np.where(np.isfinite(t) & (t >= 0) & (t <= 1), t, 0.0)
    # At the candidates directly: the expanded quadratics round below zero where the
    # numerator passes through zero on the edge (a sqrt of a negative, once read as inf).
    with np.errstate(divide="ignore", invalid="ignore"):
        value = np.abs(alpha + beta * t) / np.abs(gamma + delta * t)
    value = np.where(np.isnan(value), np.inf, value)
    hi, lo = np.argmax(value, axis=0), np.argmin(value, axis=0)
    take = (lambda a, i: np.take_along_axis(a, i[None], axis=0)[0])
    return take(value, hi), take(t, hi), take(value, lo), take(t, lo)


def _closed_loop_terms(kind: str, C, N0, N1, D0, D1):
    """(alpha, beta, gamma, delta) of f = (alpha + beta t)/(gamma + delta t) along an edge."""
    gamma, delta = D0 + C * N0, D1 + C * N1
    numerator = numerator_of(kind)
    if numerator == "L":
        return C * N0, C * N1, gamma, delta
    if numerator == "1":
        return D0, D1, gamma, delta
    if numerator == "P":
        return N0, N1, gamma, delta
    return C * D0, C * D1, gamma, delta          # G


def _closed_loop_value(kind: str, C, N, D):
    den = D + C * N
    numerator = numerator_of(kind)
    if numerator == "L":
        return C * N / den
    if numerator == "1":
        return D / den
    if numerator == "P":
        return N / den
    return C * D / den


def _zero_in_polygon(points) -> np.ndarray:
    """Whether 0 lies in the convex hull of complex points (..., n), per leading index."""
    angle = np.sort(np.angle(points), axis=-1)
    gaps = np.diff(np.concatenate([angle, angle[..., :1] + 2 * np.pi], axis=-1), axis=-1)
    # 0 is outside the hull iff all points fit in an open half-plane: one angular gap over pi.
    return ~(gaps.max(axis=-1) > np.pi) | np.any(np.abs(points) == 0, axis=-1)


@dataclass
class BoxExtremes:
    """|f| over the whole box at each frequency, and where it is reached.

    Attributes
    ----------
    high_db, low_db : ndarray, shape (m,)
        Largest and smallest 20 log10 |f|.
    at_high, at_low : ndarray, shape (m, p)
        The parameters of the plants that reach them.
    """

    high_db: np.ndarray
    at_high: np.ndarray
    low_db: np.ndarray
    at_low: np.ndarray


class BoxEvaluator:
    """Closed-loop magnitudes over a box at given frequencies, exact on edges for an
    affine family, on a dense sample otherwise.

    Parameters
    ----------
    plant : UncertainPlant
    edge_points, grid_points : int
        The sample of a family that is not affine (also the start points of its search).
    """

    def __init__(self, plant: UncertainPlant, edge_points: int = 8, grid_points: int = 6):
        self.plant = plant
        self.exact = plant.affine
        if self.exact:
            self.ends = plant.edges()                                         # (E, 2, p)
        else:
            self.points, _ = plant.sample_points(edge_points, grid_points)

    def extremes(self, kind: str, frequency_rad_s, controller_response) -> BoxExtremes:
        """Largest and smallest |f| of one closed-loop function over the box.

        Parameters
        ----------
        kind : str
            ``robust_stability``/``tracking`` (T), ``sensitivity``/``output_disturbance``
            (S), ``input_disturbance`` (P S) or ``effort`` (C S).
        frequency_rad_s : ndarray, shape (m,)
        controller_response : ndarray, shape (m,)

        Returns
        -------
        BoxExtremes
        """
        w = np.atleast_1d(np.asarray(frequency_rad_s, dtype=float))
        C = np.atleast_1d(np.asarray(controller_response, dtype=complex))[None, :]
        s = 1j * w
        plant = self.plant
        if self.exact:
            Na, Da = plant.polynomials_at(self.ends[:, 0], s)
            Nb, Db = plant.polynomials_at(self.ends[:, 1], s)
            hi, t_hi, lo, t_lo = mobius_extremes(*_closed_loop_terms(kind, C, Na, Nb - Na, Da, Db - Da))
            e_hi, e_lo = np.argmax(hi, axis=0), np.argmin(lo, axis=0)
            cols = np.arange(w.size)
            where = (lambda e, t: self.ends[e, 0] + t[e, cols][:, None] * (self.ends[e, 1] - self.ends[e, 0]))
            high, low = hi[e_hi, cols], lo[e_lo, cols]
            at_high, at_low = where(e_hi, t_hi), where(e_lo, t_lo)
            # The smallest |f| is 0 where f's numerator (N for T and P S, D for S and C S) is 0
            # somewhere in the box: where 0 lies in that polynomial's polygon of vertex values.
            Nv, Dv = plant.polynomials_at(plant.vertices(), s)
            top = Nv if numerator_of(kind) in ("L", "P") else Dv
            low = np.where(_zero_in_polygon(top.T), 0.0, low)
            return BoxExtremes(_db(high), at_high, _db(low), at_low)
        N, D = plant.polynomials_at(self.points, s)
        value = np.abs(_closed_loop_value(kind, C, N, D))
        i_hi, i_lo = np.argmax(value, axis=0), np.argmin(value, axis=0)
        cols = np.arange(w.size)
        return BoxExtremes(_db(value[i_hi, cols]), self.points[i_hi], _db(value[i_lo, cols]), self.points[i_lo])


@dataclass
class WorstCase:
    """One spec's worst case over the box.

    Attributes
    ----------
    name : str
    frequency_rad_s : ndarray, shape (m,)
    margin_db : ndarray, shape (m,)
        Worst margin over the box at each frequency, dB (nan where the spec does not apply).
    worst_parameters : ndarray, shape (m, p)
        The plant that sets it.
    margin_db_refined : float
        The worst margin after refining the frequency (and, for a search, the plant).
    frequency_rad_s_refined : float
    parameters_refined : ndarray, shape (p,)
    """

    name: str
    frequency_rad_s: np.ndarray
    margin_db: np.ndarray
    worst_parameters: np.ndarray
    margin_db_refined: float
    frequency_rad_s_refined: float
    parameters_refined: np.ndarray


@dataclass
class StabilityVerdict:
    """Robust stability of the closed loop over the box.

    Attributes
    ----------
    stable : bool
    proven : bool
        Proven for the whole box (edge theorem, or the vertex hull); False: no
        unstable plant found by the search, not proven.
    method : str
    margin_per_s : float
        Minus the largest real part of a closed-loop pole found over the box, 1/s.
    worst_parameters : ndarray, shape (p,)
        The plant with that pole (an unstable one if any was found).
    """

    stable: bool
    proven: bool
    method: str
    margin_per_s: float
    worst_parameters: np.ndarray


@dataclass
class Certificate:
    """Every spec's worst case over the box, and robust stability.

    Attributes
    ----------
    method : str
        ``edges (exact)`` or ``search``.
    specs : list of WorstCase
    stability : StabilityVerdict
    tracking_high_db, tracking_low_db : ndarray or None
        max and min over the box of |T| at each frequency (no prefilter), dB.
    names : tuple of str
        The parameters.
    """

    method: str
    specs: list
    stability: StabilityVerdict
    tracking_high_db: Optional[np.ndarray]
    tracking_low_db: Optional[np.ndarray]
    names: tuple = field(default_factory=tuple)

    def spec(self, name: str) -> WorstCase:
        """One spec's worst case.

        Parameters
        ----------
        name : str
            The spec's name: a requirement's, ``tracking`` or ``tracking_spread``.

        Raises
        ------
        KeyError
            No spec has that name (the message lists the specs there are).
        """
        for spec in self.specs:
            if spec.name == name:
                return spec
        raise KeyError(f"no spec {name!r}; specs: {', '.join(s.name for s in self.specs)}")


def _margin_rows(evaluator: BoxEvaluator, w, C, requirements, tracking, prefilter_response,
                 tracking_slack_fraction):
    """[(name, margin (m,), parameters (m, p))] and the |T| extremes."""
    rows = []
    for req in requirements:
        ext = evaluator.extremes(req.kind, w, C)
        margin = _db(req.weight.magnitude(w)) - ext.high_db
        rows.append((req.name, np.where(req.applies(w), margin, np.nan), ext.at_high))
    t_hi = t_lo = None
    if tracking is not None:
        ext = evaluator.extremes("tracking", w, C)
        t_hi, t_lo = ext.high_db, ext.low_db
        on = tracking.applies(w)
        if prefilter_response is None:
            margin = tracking.spread_db(w) * (1 - tracking_slack_fraction) - (t_hi - t_lo)
            rows.append(("tracking_spread", np.where(on, margin, np.nan), ext.at_high))
        else:
            f_db = _db(prefilter_response)
            over = _db(tracking.upper(w)) - (f_db + t_hi)
            under = (f_db + t_lo) - _db(tracking.lower(w))
            margin = np.minimum(over, under)
            at = np.where((over <= under)[:, None], ext.at_high, ext.at_low)
            rows.append(("tracking", np.where(on, margin, np.nan), at))
    return rows, t_hi, t_lo


def certify(controller: Zpk, plant: UncertainPlant, requirements: Sequence[Requirement],
            tracking: Optional[Tracking], frequency_rad_s, prefilter: Optional[Zpk] = None,
            controller_response=None, tracking_slack_fraction: float = 0.0) -> Certificate:
    """Every spec's worst case over the whole box, and robust stability.

    Parameters
    ----------
    controller : Zpk or None
        C(s): its polynomials decide stability; its response the margins unless
        ``controller_response`` is given. None: no stability verdict (a sampled
        controller, whose stability the sampled plants' poles decide), and
        ``controller_response`` is needed.
    plant : UncertainPlant
    requirements : sequence of Requirement
    tracking : Tracking, optional
    frequency_rad_s : ndarray, shape (m,)
        The grid; the worst frequency is refined between its points.
    prefilter : Zpk, optional
        With it, tracking is |F T| between |T_L| and |T_U| (row ``tracking``);
        without, the loop-only spread (row ``tracking_spread``).
    controller_response : callable, optional
        ``controller_response(w) -> C(jw)`` replacing the controller's own (the
        sampled controller's equivalent).
    tracking_slack_fraction : float
        Fraction of the allowed spread kept back (without a prefilter).

    Returns
    -------
    Certificate
    """
    w = np.asarray(frequency_rad_s, dtype=float)
    respond = controller_response or controller.response
    evaluator = BoxEvaluator(plant)
    f_at = None if prefilter is None else prefilter.response
    rows, t_hi, t_lo = _margin_rows(evaluator, w, respond(w), requirements, tracking,
                                    None if prefilter is None else prefilter.response(w), tracking_slack_fraction)

    def box_margin(name, x):
        """Worst margin over the box of one spec at one frequency 10**x."""
        wk = np.array([10.0 ** x])
        one, _, _ = _margin_rows(evaluator, wk, respond(wk), [r for r in requirements if r.name == name],
                                 tracking if name.startswith("tracking") else None,
                                 None if f_at is None else f_at(wk), tracking_slack_fraction)
        value = one[0][1][0]
        # Outside the spec's range: a large finite value keeps the scalar search's arithmetic finite.
        return (1e6 if not np.isfinite(value) else float(value)), one[0][2][0]

    specs = []
    logw = np.log10(w)
    for name, margin, at in rows:
        filled = np.where(np.isnan(margin), np.inf, margin)
        best = (float(np.min(filled)), float(w[int(np.argmin(filled))]), at[int(np.argmin(filled))])
        if np.isfinite(best[0]):
            interior = np.r_[True, filled[1:] <= filled[:-1]] & np.r_[filled[:-1] <= filled[1:], True]
            minima = np.flatnonzero(interior & np.isfinite(filled))
            for k in minima[np.argsort(filled[minima])][:4]:
                lo, hi = logw[max(k - 1, 0)], logw[min(k + 1, w.size - 1)]
                if hi <= lo:
                    continue
                res = optimize.minimize_scalar(lambda x: box_margin(name, x)[0], bounds=(lo, hi), method="bounded",
                                               options={"xatol": 1e-6})
                value, q = box_margin(name, res.x)
                if value < best[0]:
                    best = (value, float(10 ** res.x), q)
            if not evaluator.exact:
                best = _search_plant(name, best, evaluator, requirements, tracking, respond, f_at,
                                     tracking_slack_fraction, logw)
        specs.append(WorstCase(name, w, margin, at, best[0], best[1], np.asarray(best[2], dtype=float)))
    stability = (robust_stability(controller, plant) if controller is not None
                 else StabilityVerdict(True, False, "not checked", np.nan, plant.nominal))
    return Certificate(EXACT if evaluator.exact else SEARCH, specs, stability, t_hi, t_lo, plant.names)


def _search_plant(name, best, evaluator, requirements, tracking, respond, f_at, slack, logw):
    """Local search over (parameters, log frequency) from the worst sampled plant (a family that is not affine)."""
    if name == "tracking_spread":
        return best                       # a spread needs two plants: the sample decides it
    plant = evaluator.plant
    span = plant.high - plant.low
    free = span > 0
    single = BoxEvaluator.__new__(BoxEvaluator)
    single.plant, single.exact = plant, False

    def margin_at(u, x):
        q = plant.low.copy()
        q[free] = plant.low[free] + np.clip(u, 0, 1) * span[free]
        single.points = q[None, :]
        wk = np.array([10.0 ** x])
        one, _, _ = _margin_rows(single, wk, respond(wk), [r for r in requirements if r.name == name],
                                 tracking if name.startswith("tracking") else None,
                                 None if f_at is None else f_at(wk), slack)
        value = one[0][1][0]
        return (1e6 if np.isnan(value) else float(value)), q

    value0, w0, q0 = best
    x0 = np.log10(w0)
    step = logw[1] - logw[0] if logw.size > 1 else 0.1
    # The frequency stays where the spec applies: past its end the margin is a flat 1e6, and a
    # finite difference reaching into it stops the search.
    low_x, high_x = x0 - 3 * step, x0 + 3 * step
    where = next((r for r in requirements if r.name == name), tracking)
    low_x = max(low_x, np.log10(max(where.frequency_min_rad_s, 1e-300)))
    high_x = min(high_x, np.log10(where.frequency_max_rad_s))
    if high_x < low_x:
        low_x = high_x = x0
    # From the worst sampled plants at this frequency (not one start: the box may hold several valleys).
    starts = [np.asarray(q0, dtype=float)]
    sampled = _per_plant_margins(name, evaluator, requirements, tracking, respond, f_at, w0)
    if sampled is not None:
        starts += [evaluator.points[i] for i in np.argsort(sampled)[:4]]
    best_value, best_w, best_q = value0, w0, q0
    for q_start in starts:
        u0 = (q_start[free] - plant.low[free]) / span[free]
        z0 = np.r_[u0, np.clip(x0, low_x, high_x)]
        res = optimize.minimize(lambda z: margin_at(z[:-1], z[-1])[0], z0, method="L-BFGS-B",
                                bounds=[(0.0, 1.0)] * int(free.sum()) + [(low_x, high_x)], options={"maxiter": 200})
        value, q = margin_at(res.x[:-1], res.x[-1])
        if value < best_value:
            best_value, best_w, best_q = value, float(10 ** res.x[-1]), q
    return best_value, best_w, best_q


def _per_plant_margins(name, evaluator, requirements, tracking, respond, f_at, w):
    """Each sampled plant's own margin of one spec at one frequency (None for the spread)."""
    if name == "tracking_spread":
        return None
    plant = evaluator.plant
    wk = np.array([w])
    N, D = plant.polynomials_at(evaluator.points, 1j * wk)
    C = respond(wk)[None, :]
    if name == "tracking":
        f_db = _db(f_at(wk))[0]
        t_db = _db(_closed_loop_value("tracking", C, N, D))[:, 0] + f_db
        return np.minimum(_db(tracking.upper(wk))[0] - t_db, t_db - _db(tracking.lower(wk))[0])
    req = next(r for r in requirements if r.name == name)
    return _db(req.weight.magnitude(wk))[0] - _db(_closed_loop_value(req.kind, C, N, D))[:, 0]


def characteristic(controller: Zpk, plant: UncertainPlant, q) -> np.ndarray:
    """den_C den_P(q) + num_C num_P(q) for points q (n, p): coefficient rows (n, k).

    Parameters
    ----------
    controller : Zpk
        The continuous controller C(s).
    plant : UncertainPlant
        The parametric plant.
    q : array_like, shape (n, p) or (p,)
        Points of the parameter box, in the parameters' own values (``plant.names`` order).

    Returns
    -------
    ndarray, shape (n, k)
        The closed-loop characteristic polynomial at each point, highest power first, rows
        zero-padded in front to one length.
    """
    num_g, den_g = controller.num_den()
    num, den = plant.coefficients(np.atleast_2d(q))
    rows = [np.polyadd(np.polymul(den_g, d), np.polymul(num_g, n)) for n, d in zip(num, den)]
    width = max(len(r) for r in rows)
    return np.array([np.pad(r, (width - len(r), 0)) for r in rows])


def _max_real_root(c) -> float:
    c = np.trim_zeros(np.asarray(c, dtype=float), "f")
    return float(np.roots(c).real.max()) if c.size > 1 else -np.inf


def _jw_polys(c):
    """Real and imaginary parts of c(jw) as polynomials in w (highest first)."""
    powers = np.arange(c.size - 1, -1, -1)
    z = c * (1j ** powers)
    return np.real(z), np.imag(z)


def segment_crossing(p0, p1) -> Optional[tuple]:
    """A root of p0 + t (p1 - p0) on the imaginary axis for some t in [0, 1], or None.

    Parameters
    ----------
    p0, p1 : ndarray
        Coefficients, highest power first, same length.

    Returns
    -------
    (t, w) or None
    """
    d = p1 - p0
    r0, i0 = _jw_polys(p0)
    rd, idd = _jw_polys(d)
    g = np.polysub(np.polymul(r0, idd), np.polymul(i0, rd))
    g = np.trim_zeros(g, "f")
    candidates = [0.0]
    if g.size > 1:
        roots = np.roots(g)
        candidates += [float(r.real) for r in roots if abs(r.imag) <= 1e-7 * max(1.0, abs(r)) and r.real > 0]
    scale = np.abs(p0).sum() + np.abs(p1).sum()
    for w in candidates:
        a, b = np.polyval(p0, 1j * w), np.polyval(d, 1j * w)
        if abs(b) == 0:
            continue
        t = float(np.real(-a * np.conj(b)) / abs(b) ** 2)
        if -1e-12 <= t <= 1 + 1e-12 and abs(a + t * b) <= 1e-9 * scale * max(1.0, w) ** (p0.size - 1):
            return min(max(t, 0.0), 1.0), w
    return None


def robust_stability(controller: Zpk, plant: UncertainPlant, samples_per_segment: int = 17) -> StabilityVerdict:
    """Whether every closed loop of the box is stable, and its worst pole.

    Parameters
    ----------
    controller : Zpk
    plant : UncertainPlant
    samples_per_segment : int
        Points along each segment for the worst pole (the crossing test is exact).

    Returns
    -------
    StabilityVerdict
    """
    vertices = plant.vertices()
    chars = characteristic(controller, plant, vertices)
    lead = chars[:, 0]
    if plant.affine:
        ends = plant.edges()
        segments = [(characteristic(controller, plant, e[:1])[0], characteristic(controller, plant, e[1:])[0], e)
                    for e in ends]
        method = "edge theorem (exact)"
    elif plant.multilinear:
        # The mapping theorem: a multilinear family's polynomials lie in the convex hull of
        # the vertex polynomials, whose edges are among the segments between two vertices.
        pairs = [(i, j) for i in range(len(vertices)) for j in range(i + 1, len(vertices))]
        segments = [(chars[i], chars[j], np.array([vertices[i], vertices[j]])) for i, j in pairs]
        method = "vertex hull (mapping theorem)"
    else:
        segments, method = [], "search (not proven)"
    t = np.linspace(0, 1, samples_per_segment)
    worst, worst_q = -np.inf, plant.nominal
    crossing = None
    for p0, p1, ends in segments:
        for tk in t:
            value = _max_real_root(p0 + tk * (p1 - p0))
            if value > worst:
                worst, worst_q = value, ends[0] + tk * (ends[1] - ends[0])
        if crossing is None and max(_max_real_root(p0), _max_real_root(p1)) < 0:
            hit = segment_crossing(p0, p1)
            if hit is not None:
                crossing = (ends[0] + hit[0] * (ends[1] - ends[0]))
    degree_drops = np.ptp(np.sign(lead)) > 0 or np.any(lead == 0)
    proven_stable = bool(segments) and worst < 0 and crossing is None and not degree_drops
    if (plant.affine and segments) or proven_stable:
        if crossing is not None and worst < 0:
            worst, worst_q = 0.0, crossing
        return StabilityVerdict(bool(proven_stable), True, method, float(-worst), np.asarray(worst_q, dtype=float))
    # A family that is not affine, and the hull test failed: search for an unstable plant.
    points, _ = plant.sample_points(6, 5)
    free = plant.high > plant.low
    values = np.array([_max_real_root(c) for c in characteristic(controller, plant, points)])
    order = np.argsort(values)[::-1][:4]
    best, best_q = float(values[order[0]]), points[order[0]]
    span = plant.high - plant.low

    def neg_pole(u):
        q = plant.low.copy()
        q[free] = plant.low[free] + np.clip(u, 0, 1) * span[free]
        return -_max_real_root(characteristic(controller, plant, q[None])[0])

    for i in order:
        u0 = (points[i][free] - plant.low[free]) / span[free]
        res = optimize.minimize(neg_pole, u0, method="Nelder-Mead", bounds=[(0, 1)] * int(free.sum()),
                                options={"maxiter": 400, "xatol": 1e-6, "fatol": 1e-9})
        if -res.fun > best:
            best = float(-res.fun)
            best_q = plant.low.copy()
            best_q[free] = plant.low[free] + np.clip(res.x, 0, 1) * span[free]
    return StabilityVerdict(bool(best < 0), False, "search (not proven)", float(-best), np.asarray(best_q, dtype=float))
