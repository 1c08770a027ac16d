"""Loop shaping: score a controller against the bounds, and search a fixed
controller structure for the least noise-band gain (:mod:`hydrosize.qft.noise`)
that meets them.

For a controller shape (its corners), the least gain whose nominal loop clears
every design frequency's bound (exactly, at the loop's own phase) and is
nominally stable is found from the bounds' forbidden gain intervals
(:class:`_GainSearch`), so the global search (differential evolution from
starts over the structure's limiting cases, then Nelder-Mead) is over the
corners only. Then the loop is checked, over the whole parameter box where
there is one (:mod:`hydrosize.qft.certify`); the worst plants and frequencies
found join the design set and the search is polished again (cutting planes) until
the check passes.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional, Sequence

import numba
import numpy as np
from scipy import optimize

from hydrosize.lti import PlantFamily, Zpk
from hydrosize.qft.analysis import max_real_pole, spec_margins
from hydrosize.qft.bounds import MarginEvaluator, compute_bounds, tracking_points
from hydrosize.qft.noise import CONTINUOUS_BAND_DECADES, band_peak_db, noise_grid
from hydrosize.qft.requirements import Requirement, Tracking
from hydrosize.qft.templates import Template, compute_template

__all__ = ["CLIP_MARGIN_DECADES", "auto_design", "AutoDesign", "bound_margins_db", "ControllerStructure",
           "limiting_cases", "NoiseCost", "Sampling", "search_tracking_points"]


@dataclass(frozen=True)
class ControllerStructure:
    """The controller's structure for the automatic search.

    Attributes
    ----------
    integrators : int
    real_zeros, real_poles : int
    complex_zero_pairs, complex_pole_pairs : int
    """

    integrators: int = 1
    real_zeros: int = 2
    real_poles: int = 2
    complex_zero_pairs: int = 0
    complex_pole_pairs: int = 0

    @property
    def size(self) -> int:
        """Number of search variables."""
        return 1 + self.real_zeros + self.real_poles + 2 * (self.complex_zero_pairs + self.complex_pole_pairs)

    def controller(self, x) -> Zpk:
        """Decode search variables (log10 gain, log10 corners, zetas) into a :class:`Zpk`.

        Parameters
        ----------
        x : array_like, shape (size,)
            log10 of the gain; log10 of each real zero's, then each real pole's corner (rad/s);
            then per complex zero pair and per complex pole pair, log10 of its natural frequency
            (rad/s) and its damping ratio.
        """
        x = np.asarray(x, dtype=float)
        i = 1
        zeros = tuple(10 ** x[i:i + self.real_zeros]); i += self.real_zeros
        poles = tuple(10 ** x[i:i + self.real_poles]); i += self.real_poles
        cz = tuple((10 ** x[i + 2 * j], x[i + 2 * j + 1]) for j in range(self.complex_zero_pairs))
        i += 2 * self.complex_zero_pairs
        cp = tuple((10 ** x[i + 2 * j], x[i + 2 * j + 1]) for j in range(self.complex_pole_pairs))
        return Zpk(float(10 ** x[0]), tuple(sorted(zeros)), tuple(sorted(poles)), cz, cp, self.integrators)

    def search_box(self, corner_range_rad_s, gain_range=(1e-3, 1e12)):
        """Bounds of the search variables.

        Parameters
        ----------
        corner_range_rad_s : (float, float)
            Lowest and highest corner (and natural) frequency, rad/s; the bounds are their log10.
        gain_range : (float, float)
            Lowest and highest gain (linear); the bounds are their log10.

        Returns
        -------
        list of (float, float)
            One (low, high) per variable, in the order :meth:`controller` decodes; damping
            ratios between 0.05 and 1.5.
        """
        lo, hi = np.log10(corner_range_rad_s)
        box = [tuple(np.log10(gain_range))] + [(lo, hi)] * (self.real_zeros + self.real_poles)
        box += [(lo, hi), (0.05, 1.5)] * (self.complex_zero_pairs + self.complex_pole_pairs)
        return box


def search_tracking_points(template: Template) -> list:
    """The template points whose pairs the search's tracking bound uses, per design frequency:
    its two outer convex hulls (every point of a template of at most 24), as
    :func:`~hydrosize.qft.bounds.tracking_points`. The extremes of |T_i| lie on them in
    practice; a pair they miss is found by the dense check and cut in.

    Parameters
    ----------
    template : Template
        The design template.

    Returns
    -------
    list of ndarray of int
        One index array per design frequency.
    """
    return tracking_points(template, layers=2, all_below=24)


def bound_margins_db(controller: Zpk, template: Template, requirements, tracking=None,
                     tracking_slack_fraction: float = 0.0, tracking_index=None) -> dict:
    """Margin of the nominal loop from each spec's bound at each design frequency.

    The bounds are computed exactly at the nominal loop's own phase (no phase grid).

    Parameters
    ----------
    controller : Zpk
    template : Template
    requirements : sequence of Requirement
    tracking : Tracking, optional
    tracking_slack_fraction : float
    tracking_index : list of ndarray, optional

    Returns
    -------
    dict of str -> ndarray, shape (K,)
        dB; negative inside the bound (inf: no bound at that phase).
    """
    loop = controller.response(template.frequency_rad_s) * template.nominal
    phase = np.degrees(np.angle(loop))[:, None]
    bounds = compute_bounds(template, requirements, tracking, phase_deg=phase,
                            tracking_slack_fraction=tracking_slack_fraction, tracking_index=tracking_index)
    m_db = 20 * np.log10(np.abs(loop))[:, None]
    return {name: b.margin_db(m_db)[:, 0] for name, b in bounds.per_spec.items()}


@dataclass
class AutoDesign:
    """The result of the automatic loop shaping.

    Attributes
    ----------
    controller : Zpk
    structure : ControllerStructure
    design_frequency_rad_s : ndarray
        Final design frequencies (the initial set plus the cuts added).
    added_plants : int
        Plants added to the template by the cuts.
    bound_margins_db : dict of str -> ndarray
        Each spec's margin at the design frequencies.
    rounds : int
    wall_time_s : float
    converged : bool
        The dense check passed.
    starts : list of float
        Every start's cost (dB: the noise-band gain, or the high-frequency gain) from its
        first global search (the spread over starts); the cutting planes then refine the
        best of them.
    cost_db : float
        The design's cost, dB: its noise-band gain (or high-frequency gain).
    """

    controller: Zpk
    structure: ControllerStructure
    design_frequency_rad_s: np.ndarray
    added_plants: int
    bound_margins_db: dict
    rounds: int
    wall_time_s: float
    converged: bool
    starts: list = None
    cost_db: float = np.nan


@numba.njit(cache=True, inline="always")
def _forbid(A, B, C, below, above, lo, hi, count):
    """Append the forbidden gains of A m^2 + B m + C > 0 (an interval (r1, r2) of |L| = m
    forbids the gains (r1 below, r2 above): ``below`` and ``above`` carry the loop's unit-gain
    magnitude and the demanded margin); return the new count. Linear, not log10: no logarithm
    per interval (there are ~10^4 a call)."""
    scale = abs(A) + abs(B) + abs(C)
    if abs(A) <= 1e-13 * scale:
        if B > 0:
            r = -C / B
            lo[count] = r * below if r > 0 else 0.0
            hi[count] = np.inf
            return count + 1
        if B < 0:
            r = -C / B
            if r > 0:
                lo[count], hi[count] = 0.0, r * above
                return count + 1
            return count
        if C > 0:
            lo[count], hi[count] = 0.0, np.inf
            return count + 1
        return count
    disc = B * B - 4.0 * A * C
    if disc <= 0.0:
        if A > 0:
            lo[count], hi[count] = 0.0, np.inf
            return count + 1
        return count
    sq = np.sqrt(disc)
    q = -0.5 * (B + sq) if B >= 0 else -0.5 * (B - sq)
    ra = q / A
    rb = C / q if q != 0 else ra
    r1, r2 = min(ra, rb), max(ra, rb)
    if A > 0:
        if r1 > 0:
            lo[count], hi[count] = 0.0, r1 * above
            count += 1
        lo[count] = r2 * below if r2 > 0 else 0.0
        hi[count] = np.inf
        return count + 1
    if r2 > 0:
        lo[count] = r1 * below if r1 > 0 else 0.0
        hi[count] = r2 * above
        return count + 1
    return count


@numba.njit(cache=True)
def _allowed_gains(r, theta, m1, phase, kinds, w2, on, delta2, tracking_on, pairs, widen, gaps, floor):
    """The first ``gaps`` allowed log10 gains at or above ``floor``: starts of the gaps
    between the forbidden intervals of every spec, plant (pair, for tracking) and
    frequency; +inf past the last."""
    K, n = r.shape
    size = 2 * (kinds.size * K * n + K * pairs.shape[0]) + 1
    lo = np.empty(size)
    hi = np.empty(size)
    count = 0
    cosines = np.empty(n)
    clearance = 10.0 ** widen
    for k in range(K):
        below, above = 1.0 / (m1[k] * clearance), clearance / m1[k]
        for i in range(n):
            cosines[i] = np.cos(phase[k] + theta[k, i])
        for s in range(kinds.size):
            if not on[s, k]:
                continue
            for i in range(n):
                c = cosines[i]
                ww = w2[s, k, i]
                ri = r[k, i]
                if kinds[s] == 0:      # |L/(1+L)| <= W
                    count = _forbid((1 - ww) * ri * ri, -2 * ww * ri * c, -ww, below, above, lo, hi, count)
                else:                  # |1/(1+L)| <= W
                    count = _forbid(-ww * ri * ri, -2 * ww * ri * c, 1 - ww, below, above, lo, hi, count)
        if tracking_on[k]:
            d2 = delta2[k]
            for p in range(pairs.shape[0]):
                i, j = pairs[p, 0], pairs[p, 1]
                ri, rj = r[k, i], r[k, j]
                ci, cj = cosines[i], cosines[j]
                # r_i^2 |1 + L_j|^2 <= delta^2 r_j^2 |1 + L_i|^2 (bounds._tracking_intervals)
                count = _forbid(ri * ri * rj * rj * (1 - d2), 2 * ri * rj * (ri * cj - d2 * rj * ci),
                                ri * ri - d2 * rj * rj, below, above, lo, hi, count)
    out = np.full(gaps, np.inf)
    x = 10.0 ** floor         # the search box's least gain
    nudge = 10.0 ** 1e-12
    for g in range(gaps):
        # Push x past every interval that holds it (a fixed point: no sort).
        moved = True
        while moved:
            moved = False
            for t in range(count):
                if lo[t] < x < hi[t]:
                    x = hi[t]
                    moved = True
        if x == np.inf:
            break
        out[g] = np.log10(x)
        nxt = np.inf
        for t in range(count):
            if x < lo[t] < nxt:
                nxt = lo[t]
        if nxt == np.inf:
            break
        x = nxt * nudge
    return out


@numba.njit(cache=True)
def _hurwitz(char):
    """Every root of ``char`` (highest power first) in the open left half plane, from the
    eigenvalues of its companion matrix (as ``np.roots``)."""
    first = -1
    for i in range(char.size):
        if char[i] != 0.0:
            first = i
            break
    if first < 0 or char[-1] == 0.0:
        return False          # no polynomial, or a root at 0
    p = char[first:]
    m = p.size - 1
    if m < 1:
        return False          # no root: no stable loop
    companion = np.zeros((m, m), dtype=np.complex128)   # complex: numba's real eigvals refuses complex roots
    for i in range(m):
        companion[0, i] = -p[i + 1] / p[0]
    for i in range(1, m):
        companion[i, i - 1] = 1.0
    return np.linalg.eigvals(companion).real.max() < 0


@numba.njit(cache=True)
def _least_stable_gain(gaps, base, top):
    """The first allowed log10 gain (just past a gap's start) at which ``base + 10^x top``
    is Hurwitz; NaN when none of ``gaps`` is."""
    size = max(base.size, top.size)
    for x in gaps:
        if not np.isfinite(x):
            break
        x = x + 1e-9
        char = np.zeros(size)
        char[size - base.size:] += base
        char[size - top.size:] += 10.0 ** x * top
        if _hurwitz(char):
            return x
    return np.nan


@numba.njit(cache=True)
def _unit_dc_polynomial(corners):
    """prod (s/c + 1) over ``corners``, highest power first."""
    p = np.ones(1)
    for c in corners:
        q = np.zeros(p.size + 1)
        q[:p.size] += p / c
        q[1:] += p
        p = q
    return p


@numba.njit(cache=True)
def _shape_db(s, zeros, poles, integrators):
    """20 log10 |prod(1 + s/z) / (prod(1 + s/p) s^integrators)| at each ``s``."""
    out = np.empty(s.size)
    for k in range(s.size):
        shape = 1.0 + 0j
        for z in zeros:
            shape *= 1 + s[k] / z
        for p in poles:
            shape /= 1 + s[k] / p
        out[k] = 20 * np.log10(abs(shape / s[k] ** integrators))
    return out


@numba.njit(cache=True)
def _real_corner_gain(s, p0, zeros, poles, integrators, num_p0, den_p0, r, theta, kinds, w2, on, delta2,
                      tracking_on, pairs, widen, floor, noise_s, noise_logw, noise_plant_db, noise_low,
                      noise_decades, noise_cost):
    """:meth:`_GainSearch.gain` for a controller of real corners only, in one compiled call:
    (log10 gain or NaN, high-frequency gain of the unit-gain shape in dB, the cost in dB:
    the noise-band gain at that gain, or with ``noise_cost`` false the high-frequency gain)."""
    K = s.size
    m1 = np.empty(K)
    phase = np.empty(K)
    for k in range(K):
        shape = 1.0 + 0j
        for z in zeros:
            shape *= 1 + s[k] / z
        for p in poles:
            shape /= 1 + s[k] / p
        loop = shape / s[k] ** integrators * p0[k]
        m1[k], phase[k] = abs(loop), np.angle(loop)
    hf_db = 20 * (np.sum(np.log10(poles)) - np.sum(np.log10(zeros)))
    gaps = _allowed_gains(r, theta, m1, phase, kinds, w2, on, delta2, tracking_on, pairs, widen, 4, floor)
    den_g = np.concatenate((_unit_dc_polynomial(poles), np.zeros(integrators)))
    x = _least_stable_gain(gaps, np.convolve(den_g, den_p0), np.convolve(_unit_dc_polynomial(zeros), num_p0))
    if np.isnan(x) or not noise_cost:
        return x, hf_db, hf_db + 20 * x
    shape_db = _shape_db(noise_s, zeros, poles, integrators)
    return x, hf_db, band_peak_db(noise_logw, shape_db + noise_plant_db, shape_db, x, noise_low, noise_decades)[0]


@numba.njit(cache=True)
def _population_cost(corners, real_zeros, s, p0, integrators, num_p0, den_p0, r, theta, kinds, w2, on, delta2,
                     tracking_on, pairs, widen, floor, noise_s, noise_logw, noise_plant_db, noise_low,
                     noise_decades, noise_cost):
    """:meth:`_GainSearch.cost` of every column of ``corners`` (log10 rad/s, real zeros first):
    one compiled call a generation of the global search."""
    out = np.empty(corners.shape[1])
    for m in range(corners.shape[1]):
        zeros = 10.0 ** corners[:real_zeros, m]
        poles = 10.0 ** corners[real_zeros:, m]
        x, hf_db, cost_db = _real_corner_gain(s, p0, zeros, poles, integrators, num_p0, den_p0, r, theta, kinds,
                                              w2, on, delta2, tracking_on, pairs, widen, floor, noise_s,
                                              noise_logw, noise_plant_db, noise_low, noise_decades, noise_cost)
        out[m] = INFEASIBLE_COST_DB + hf_db if np.isnan(x) else cost_db
    return out


@dataclass(frozen=True)
class NoiseCost:
    """What the search's cost needs of the noise band (:mod:`hydrosize.qft.noise`): a grid
    over it, the nominal plant there, and how its ends are found.

    Attributes
    ----------
    s : ndarray of complex
        j times the grid's frequencies, warped for a sampled controller (C(z) at w is
        C(s) at the warped frequency).
    log_frequency : ndarray
        log10 of the grid's frequencies (rad/s).
    plant_db : ndarray
        The nominal plant there (its hold equivalent when sampled), dB.
    low_log_w : float
        log10 of a stated low end; NaN: the nominal crossover.
    band_decades : float
        The band's width above its low end; NaN: to the grid's end.
    enabled : bool
        False: the cost is the classic high-frequency gain (``cost: high_frequency_gain``).
    """

    s: np.ndarray
    log_frequency: np.ndarray
    plant_db: np.ndarray
    low_log_w: float
    band_decades: float
    enabled: bool = True

    @classmethod
    def build(cls, family: PlantFamily, design_frequency_rad_s, sampling: Optional["Sampling"] = None,
              band_rad_s=None, enabled: bool = True) -> "NoiseCost":
        """The grid for ``family``'s nominal plant: the stated band, else from a decade below the
        design frequencies to the Nyquist frequency (sampled) or three decades above them."""
        w_design = np.asarray(design_frequency_rad_s, dtype=float)
        if band_rad_s is not None:
            w = noise_grid(*band_rad_s)
            low, decades = float(np.log10(band_rad_s[0])), np.nan
        elif sampling is not None:
            w = noise_grid(min(w_design.min() / 10, 0.01 * sampling.nyquist_rad_s), sampling.nyquist_rad_s)
            low, decades = np.nan, np.nan
        else:
            w = noise_grid(w_design.min() / 10, w_design.max() * 10 ** (CONTINUOUS_BAND_DECADES + 1))
            low, decades = np.nan, CONTINUOUS_BAND_DECADES
        nominal = family.take([family.nominal_index])
        plant = nominal.response(w)[0] if sampling is None else sampling.plant_response(nominal, w)[0]
        s = 1j * (w if sampling is None else sampling.warped(w))
        return cls(s, np.log10(w), 20 * np.log10(np.abs(plant)), low, decades, enabled)


# The cost of a shape with no stable feasible gain: this plus the shape's high-frequency gain
# (so that the global search still sees a slope), far above every feasible one.
INFEASIBLE_COST_DB = 1e4


def _feasible(cost_db: float) -> bool:
    """A cost of a shape with a stable feasible gain (an infeasible one's is ~1e4 dB)."""
    return cost_db < 0.5 * INFEASIBLE_COST_DB


class _GainSearch:
    """The search's cost for one design template: for a shape (unit-gain controller)
    the least gain, at or above the search box's 10^-3, whose nominal loop clears every
    bound by ``margin_db``; of the first four such gaps between forbidden intervals, the
    start of the first whose nominal closed loop is stable. The cost is the controller's
    noise-band gain at that gain (:class:`NoiseCost`; or its high-frequency gain), dB;
    none stable: a cost above 10^4.

    Eliminating the gain exactly (it moves |L_0| and not its phase, so each
    bound forbids intervals of it) leaves the global search the corners only.
    """

    # The gain returned when no gap of the first four holds a stable loop (the search box's top).
    INFEASIBLE_LOG_GAIN = 12.0

    def __init__(self, template: Template, requirements, tracking, structure: ControllerStructure,
                 num_p0, den_p0, margin_db: float, tracking_slack_fraction: float,
                 sampling: Optional[Sampling] = None, noise: Optional[NoiseCost] = None):
        evaluator = MarginEvaluator(template, requirements, tracking, tracking_slack_fraction)
        self.structure = structure
        w = template.frequency_rad_s
        self.s = 1j * (w if sampling is None else sampling.warped(w))
        self.p0 = template.nominal
        self.r, self.theta = evaluator.r, evaluator.theta
        self.kinds, self.w2, self.on = evaluator._kinds, evaluator._w2, evaluator._on
        self.tracking_on = evaluator._tracking_on
        self.delta2 = 10 ** (np.maximum(evaluator._delta_db, 0.0) / 10)
        n = self.r.shape[1]
        if tracking is not None:
            keep = np.unique(np.concatenate(search_tracking_points(template)))
            self.pairs = np.array([(i, j) for i in keep for j in keep if i != j], dtype=np.int64).reshape(-1, 2)
        else:
            self.pairs = np.zeros((0, 2), dtype=np.int64)
        self.widen = margin_db / 20.0
        self.floor = float(structure.search_box((1.0, 10.0))[0][0])   # log10 of the least gain searched
        self.num_p0, self.den_p0 = num_p0, den_p0
        self.noise = noise or NoiseCost(np.ones(1, dtype=complex), np.zeros(1), np.zeros(1), np.nan, np.nan, False)
        del n

    def gain(self, x_corners):
        """(log10 gain, cost dB): the least feasible stable gain for these corners."""
        st = self.structure
        if st.complex_zero_pairs or st.complex_pole_pairs:
            return self.gain_of_shape(st.controller(np.r_[0.0, x_corners]))
        # Real corners only (the usual structure): one compiled call, ~60 000 of them a design.
        x_corners = np.asarray(x_corners, dtype=float)
        zeros = 10.0 ** x_corners[:st.real_zeros]
        poles = 10.0 ** x_corners[st.real_zeros:st.real_zeros + st.real_poles]
        nc = self.noise
        x, hf_db, cost_db = _real_corner_gain(
            self.s, self.p0, zeros, poles, st.integrators, self.num_p0, self.den_p0, self.r, self.theta,
            self.kinds, self.w2, self.on, self.delta2, self.tracking_on, self.pairs, self.widen, self.floor,
            nc.s, nc.log_frequency, nc.plant_db, nc.low_log_w, nc.band_decades, nc.enabled)
        return self._cost(x, hf_db, cost_db)

    def gain_of_shape(self, shape: Zpk):
        """:meth:`gain` for any unit-gain controller ``shape`` (complex corners too), its loop
        and polynomials built in Python."""
        num_g, den_g = shape.num_den()
        loop = np.polyval(num_g, self.s) / np.polyval(den_g, self.s) * self.p0
        gaps = _allowed_gains(self.r, self.theta, np.abs(loop), np.angle(loop), self.kinds, self.w2, self.on,
                              self.delta2, self.tracking_on, self.pairs, self.widen, 4, self.floor)
        x = _least_stable_gain(gaps, np.convolve(den_g, self.den_p0), np.convolve(num_g, self.num_p0))
        nc = self.noise
        if np.isnan(x) or not nc.enabled:
            return self._cost(x, shape.hf_gain_db, shape.hf_gain_db + 20 * x)
        with np.errstate(divide="ignore"):
            shape_db = 20 * np.log10(np.abs(np.polyval(num_g, nc.s) / np.polyval(den_g, nc.s)))
        peak = band_peak_db(nc.log_frequency, shape_db + nc.plant_db, shape_db, x, nc.low_log_w, nc.band_decades)
        return self._cost(x, shape.hf_gain_db, peak[0])

    def _cost(self, x, hf_db, cost_db):
        if np.isnan(x):
            return self.INFEASIBLE_LOG_GAIN, INFEASIBLE_COST_DB + hf_db
        return float(x), float(cost_db)

    def costs(self, corners) -> np.ndarray:
        """:meth:`cost` of every column of ``corners``, shape (variables, members): one compiled
        call for a real-corner structure."""
        st = self.structure
        corners = np.asarray(corners, dtype=float)
        if st.complex_zero_pairs or st.complex_pole_pairs:
            return np.array([self.cost(corners[:, m]) for m in range(corners.shape[1])])
        nc = self.noise
        return _population_cost(np.ascontiguousarray(corners), st.real_zeros, self.s, self.p0, st.integrators,
                                self.num_p0, self.den_p0, self.r, self.theta, self.kinds, self.w2, self.on,
                                self.delta2, self.tracking_on, self.pairs, self.widen, self.floor, nc.s,
                                nc.log_frequency, nc.plant_db, nc.low_log_w, nc.band_decades, nc.enabled)

    def cost(self, x_corners) -> float:
        """The cost (dB) at the least feasible gain."""
        return self.gain(x_corners)[1]


# The search box of the corners is widened by this many decades and clipped back: the
# clipped margin gives a corner resting on its range's end (a zero pushed out of the
# band, Table 6.1's best design) a real chance in the global search.
CLIP_MARGIN_DECADES = 1.0


# The Nelder-Mead polish: 1e-5 decades is 0.002 % of a corner frequency, 1e-5 dB of the cost.
POLISH_OPTIONS = {"xatol": 1e-5, "fatol": 1e-5, "maxiter": 2000, "maxfev": 2000}


def _pinned(box, pinned):
    """The free variables' indices, and ``full(y)``: every corner from the free ones (one point,
    shape (free,), or a generation, shape (free, members)), the ``pinned`` ones at their values,
    clipped to ``box``."""
    fixed = dict(pinned)
    free = [i for i in range(len(box)) if i not in fixed]

    def full(y):
        x = np.empty((len(box),) + np.shape(y)[1:])
        x[free] = y
        for i, v in fixed.items():
            x[i] = v
        return np.clip(x, box[:, 0, None], box[:, 1, None]) if x.ndim > 1 else np.clip(x, box[:, 0], box[:, 1])

    return free, full


def _global_search(search: "_GainSearch", box, seed, maxiter, x0=None, pinned=()):
    """Differential evolution over the clipped-wide box (the ``pinned`` corners held at
    their values), then Nelder-Mead over every corner: (cost, corners)."""
    box = np.asarray(box, dtype=float)
    free, full = _pinned(box, pinned)

    wide = [(lo - CLIP_MARGIN_DECADES, hi + CLIP_MARGIN_DECADES) if hi - lo > 2 else (lo, hi) for lo, hi in box[free]]
    # A generation at a time (one compiled call for all its members).
    found = optimize.differential_evolution(lambda y: search.costs(full(y)), wide, seed=seed, popsize=15, tol=1e-4,
                                            maxiter=maxiter, polish=False, init="sobol", vectorized=True,
                                            updating="deferred", x0=None if x0 is None else np.asarray(x0)[free])
    starts = [full(found.x)] + ([np.asarray(x0)] if x0 is not None else [])
    best = None
    for x in starts:
        x = optimize.minimize(search.cost, x, method="Nelder-Mead", bounds=box,
                              options=POLISH_OPTIONS).x
        value = search.cost(x)
        if best is None or value < best[0]:
            best = (value, np.asarray(x))
    return best


def _local_search(search: "_GainSearch", box, x0, pinned=()):
    """Nelder-Mead from ``x0`` with the ``pinned`` corners held at their values: (cost, corners)."""
    box = np.asarray(box, dtype=float)
    x0 = np.clip(np.asarray(x0, dtype=float), box[:, 0], box[:, 1])
    free, full = _pinned(box, pinned)
    y = optimize.minimize(lambda y: search.cost(full(y)), x0[free], method="Nelder-Mead", bounds=box[free],
                          options=POLISH_OPTIONS).x
    return search.cost(full(y)), full(y)


def limiting_cases(structure: "ControllerStructure", box) -> list:
    """The corners each start pins, cycling through the structure's limiting cases: none;
    a real zero at the top of its range (pushed out of the loop's band: Table 6.1's best
    design); a real pole at the bottom (a near second integrator: Table 6.1's other
    basin); none again. A global search finds a narrow basin on a range's end rarely; a start
    that pins it searches the rest of the corners in fewer dimensions.

    Parameters
    ----------
    structure : ControllerStructure
        The controller's structure (its real zeros come first among the corners, then its real poles).
    box : sequence of (float, float)
        Bounds of the search variables without the gain (``structure.search_box(...)[1:]``),
        log10 rad/s for the corners.

    Returns
    -------
    list of tuple
        Per case, the pinned ``(index, value)`` pairs (index among the variables without the
        gain, value log10 rad/s); ``()`` for a free start.
    """
    cases = [()]
    zero, pole = 0, structure.real_zeros
    if structure.real_zeros:
        cases.append(((zero, box[zero][1]),))
    if structure.real_poles:
        cases.append(((pole, box[pole][0]),))
    if len(cases) > 1:
        cases.append(())                          # free searches find the interior basins
    return cases


@dataclass(frozen=True)
class Sampling:
    """A controller that runs sampled: Tustin (bilinear) C(z) and a zero-order hold.

    Below Nyquist, the Tustin controller's response is the continuous one at the
    warped frequency ``c tan(w T/2)`` (c = 2/T, or w_p/tan(w_p T/2) prewarped at
    w_p), and the hold multiplies the plant by e^{-jwT/2} sin(wT/2)/(wT/2) (its
    fundamental; the plants' aliases above Nyquist are left out). The automatic
    design shapes this loop, so the controller that runs is the one designed.

    Attributes
    ----------
    sample_time_s : float
    prewarp_rad_s : float or None
    """

    sample_time_s: float
    prewarp_rad_s: Optional[float] = None

    @property
    def nyquist_rad_s(self) -> float:
        """pi/T, rad/s."""
        return np.pi / self.sample_time_s

    def warped(self, frequency_rad_s) -> np.ndarray:
        """The continuous frequency at which C(s) gives C(z) at each w, rad/s.

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies w of the sampled loop, rad/s (below Nyquist).
        """
        half = 0.5 * self.sample_time_s
        c = 1 / half if self.prewarp_rad_s is None else self.prewarp_rad_s / np.tan(self.prewarp_rad_s * half)
        return c * np.tan(np.asarray(frequency_rad_s, dtype=float) * half)

    def hold(self, frequency_rad_s) -> np.ndarray:
        """The zero-order hold's factor on the plant at each w.

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies w, rad/s.
        """
        x = 0.5 * np.asarray(frequency_rad_s, dtype=float) * self.sample_time_s
        return np.exp(-1j * x) * np.sinc(x / np.pi)

    def controller_response(self, controller: Zpk):
        """``w -> C(z = e^{jwT})`` times the hold: the loop's controller factor.

        Parameters
        ----------
        controller : Zpk
            The continuous controller C(s) that Tustin samples.

        Returns
        -------
        callable
            ``f(w)``: the factor at frequencies ``w``, rad/s (for use with continuous plants).
        """
        return lambda w: controller.response(self.warped(w)) * self.hold(w)

    def plant_response(self, family: PlantFamily, frequency_rad_s) -> np.ndarray:
        """Each plant's exact zero-order-hold equivalent at z = e^{jwT}, shape (n, m)
        (aliases included: a plant of relative degree one still has a fifth of its
        gain folded back at half Nyquist).

        Parameters
        ----------
        family : PlantFamily
            Rational plants.
        frequency_rad_s : array_like, shape (m,)
            Frequencies w, rad/s.
        """
        from hydrosize.qft.discretise import _zoh_plants

        z = np.exp(1j * np.asarray(frequency_rad_s, dtype=float) * self.sample_time_s)
        return np.array([np.polyval(n, z) / np.polyval(d, z) for (n, d), _ in _zoh_plants(family, self.sample_time_s)])


def _template(family, freqs, sampling: Optional[Sampling]):
    if sampling is None:
        return compute_template(family, freqs)
    return Template(np.asarray(freqs, dtype=float), sampling.plant_response(family, freqs).T.copy(),
                    family.nominal_index, family.origin)


@dataclass
class _Problem:
    """What every start of the automatic design shares (sent once to each worker)."""

    family: PlantFamily
    freqs: np.ndarray
    requirements: list
    tracking: Optional[Tracking]
    structure: ControllerStructure
    check: "_Checker"
    corner_range_rad_s: tuple
    margin_db: float
    tracking_slack_fraction: float
    max_rounds: int
    maxiter: int
    sampling: Optional[Sampling]
    noise: NoiseCost
    verbose: bool

    def search(self, family, freqs) -> "_GainSearch":
        num_p0 = np.trim_zeros(self.family.num[self.family.nominal_index], "f")
        den_p0 = self.family.den[self.family.nominal_index]
        return _GainSearch(_template(family, freqs, self.sampling), self.requirements, self.tracking,
                           self.structure, num_p0, den_p0, self.margin_db, self.tracking_slack_fraction,
                           self.sampling, self.noise)

    @property
    def box(self):
        return self.structure.search_box(self.corner_range_rad_s)[1:]

    def first(self, seed: int, pinned=()):
        """One start's global search on the initial design set: (cost dB, corners)."""
        return _global_search(self.search(self.family, self.freqs), self.box, seed, self.maxiter, pinned=pinned)

    def warm(self, controller: Zpk, seed: int) -> Optional[AutoDesign]:
        """Nelder-Mead from ``controller``'s corners, then its cutting planes; None when its
        structure is not this one's or no feasible shape is near it."""
        st = self.structure
        if (controller.integrators, len(controller.zeros_rad_s), len(controller.poles_rad_s),
                len(controller.complex_zeros), len(controller.complex_poles)) != (
                st.integrators, st.real_zeros, st.real_poles, st.complex_zero_pairs, st.complex_pole_pairs):
            return None
        x0 = np.log10(np.r_[controller.zeros_rad_s, controller.poles_rad_s])
        for wn, zeta in tuple(controller.complex_zeros) + tuple(controller.complex_poles):
            x0 = np.r_[x0, np.log10(wn), zeta]
        cost, x = _local_search(self.search(self.family, self.freqs), self.box, x0)
        if not _feasible(cost):
            return None
        design = self.refine((x, seed, ()))
        design.starts = [float(cost)]
        return design

    def refine(self, job) -> AutoDesign:
        """Cutting planes from one start: check, add the worst plants and frequencies, search
        again (holding the start's pinned corners, then polishing every corner)."""
        x, seed, pinned = job
        start = time.perf_counter()
        freqs, design_family, converged = self.freqs, self.family, False
        for rounds in range(1, self.max_rounds + 1):
            search = self.search(design_family, freqs)
            if rounds > 1:
                # A cut moves the optimum a little: polish from where it was, free and (where the
                # start pinned corners) pinned again, as the cuts can move it off the range's end
                # or keep it there. The other basins are the other starts' refinements.
                found = [_local_search(search, self.box, x, pinned=p) for p in ({(), tuple(pinned)})]
                if not _feasible(min(f[0] for f in found)):
                    # The cut left the old design infeasible with no feasible shape nearby: search
                    # globally again (from it).
                    found = [_global_search(search, self.box, seed + rounds, self.maxiter, x0=x, pinned=p)
                             for p in ({(), tuple(pinned)})]
                x = min(found, key=lambda f: f[0])[1]
            log_gain, cost = search.gain(x)
            g = self.structure.controller(np.r_[log_gain, x])
            failing, plants, more = self.check(g)
            if self.verbose:
                print(f"round {rounds}: {g.hf_gain_db:.2f} dB (cost {cost:.4g}), {g.describe()}, {freqs.size} "
                      f"frequencies, {design_family.size} plants, failing: {', '.join(failing) or 'none'}")
            if not failing:
                converged = True
                break
            freqs = np.unique(np.concatenate([freqs, more]))
            if plants is not None and plants.size:
                design_family = design_family.merged(plants)
        final = bound_margins_db(g, compute_template(design_family, freqs), self.requirements, self.tracking,
                                 self.tracking_slack_fraction)
        return AutoDesign(g, self.structure, freqs, design_family.size - self.family.size, final, rounds,
                          time.perf_counter() - start, converged, cost_db=cost)


class _Checker:
    """The dense check of the cutting planes: the worst case over the box (``box``) or
    over the sampled ``check_family``; returns (failing specs, plants to add, frequencies to add)."""

    def __init__(self, requirements, tracking, check_family, check_w, box, sampling, tracking_slack_fraction):
        self.requirements, self.tracking = requirements, tracking
        if sampling is not None:
            check_w = check_w[check_w < sampling.nyquist_rad_s * (1 - 1e-6)]
        self.check_family, self.check_w, self.box = check_family, check_w, box
        self.sampling = sampling
        self.slack = tracking_slack_fraction * 0.5
        # Sampled: the samples' exact hold equivalents beside the box's worst case (its hold is the fundamental only).
        self.check_p = (check_family.response(check_w) if sampling is None
                        else sampling.plant_response(check_family, check_w))

    def __call__(self, g: Zpk):
        failing, plants, freqs = self._samples(g) if (self.box is None or self.sampling is not None) else ([], None,
                                                                                                         np.zeros(0))
        if self.box is None:
            return failing, plants, freqs
        more_failing, more_plants, more_freqs = self._box(g)
        if plants is not None and more_plants is not None:
            plants = plants.merged(more_plants)
        return (sorted(set(failing) | set(more_failing)), plants if plants is not None else more_plants,
                np.concatenate([freqs, more_freqs]))

    def _box(self, g: Zpk):
        w = self.check_w
        from hydrosize.qft.certify import certify

        respond = None if self.sampling is None else self.sampling.controller_response(g)
        cert = certify(g, self.box, self.requirements, self.tracking, w, controller_response=respond,
                       tracking_slack_fraction=self.slack)
        failing, points, freqs = [], [], []
        for spec in cert.specs:
            if spec.margin_db_refined >= 0:
                continue
            failing.append(spec.name)
            points.append(spec.parameters_refined)
            freqs.append(spec.frequency_rad_s_refined)
            m = np.where(np.isnan(spec.margin_db), np.inf, spec.margin_db)
            interior = np.r_[True, m[1:] <= m[:-1]] & np.r_[m[:-1] <= m[1:], True]
            for k in np.flatnonzero(interior & (m < 0))[:4]:
                points.append(spec.worst_parameters[k])
                freqs.append(w[k])
        if not cert.stability.stable:
            failing.append("closed_loop_stability")
            points.append(cert.stability.worst_parameters)
        plants = self.box.family(np.array(points), ["worst case"] * len(points)) if points else None
        return failing, plants, np.array(freqs)

    def _samples(self, g: Zpk):
        w = self.check_w
        respond = g.response if self.sampling is None else (lambda x: g.response(self.sampling.warped(x)))
        margins = spec_margins(w, self.check_p, respond(w), self.requirements,
                               self.tracking, tracking_slack_fraction=self.slack)
        stable = max_real_pole(g, self.check_family) < 0
        failing = [m.name for m in margins if m.worst[0] < 0] + ([] if np.all(stable) else ["closed_loop_stability"])
        index, freqs = [], []
        for spec in margins:
            # Cut at every local minimum of a failing margin (not just the worst one).
            m = np.where(np.isnan(spec.margin_db), np.inf, spec.margin_db)
            interior = np.r_[True, m[1:] <= m[:-1]] & np.r_[m[:-1] <= m[1:], True]
            for k in np.flatnonzero(interior & (m < 0))[:4]:
                freqs.append(spec.frequency_rad_s[k])
                index.append(spec.worst_plant[k])
        if not np.all(stable):
            index.append(int(np.flatnonzero(~stable)[0]))
        plants = self.check_family.take(index) if index else None
        return failing, plants, np.array(freqs, dtype=float)


def _first(job):
    problem, seed, pinned = job
    return problem.first(seed, pinned)


def _refine(job):
    problem, x, seed, pinned = job
    return problem.refine((x, seed, pinned))


def auto_design(family: PlantFamily, design_frequency_rad_s, requirements: Sequence[Requirement],
                tracking: Optional[Tracking] = None, structure: ControllerStructure = ControllerStructure(),
                check_family: Optional[PlantFamily] = None, check_frequency_rad_s=None,
                corner_range_rad_s=(1e-3, 1e5), margin_db: float = 0.2, tracking_slack_fraction: float = 0.15,
                max_rounds: int = 6, seed: int = 0, maxiter: int = 60, restarts: int = 4, box=None,
                sampling: Optional[Sampling] = None, noise_band_rad_s=None, cost: str = "noise_band",
                warm_start: Optional[Zpk] = None, workers: int = 1, verbose: bool = False) -> AutoDesign:
    """Search ``structure`` for the least noise-band gain meeting every bound.

    Each start: a global search over the corners (differential evolution, the
    gain eliminated exactly, see :class:`_GainSearch`) polished by
    Nelder-Mead; then the dense check (the worst case over ``box`` when given,
    else the sampled ``check_family``); the worst plants and frequencies it
    finds join the design set and the search is polished again from where it
    was (cutting planes) until the check passes. ``restarts`` starts from
    different seeds; the best start and the best of another basin go on to the
    cutting planes, and the lowest cost among those that passed wins.

    Parameters
    ----------
    family : PlantFamily
        Design plants (the template's); must be rational (nominal stability is checked from poles).
    design_frequency_rad_s : array_like
        Initial design frequencies, rad/s.
    requirements : sequence of Requirement
    tracking : Tracking, optional
    structure : ControllerStructure
    check_family : PlantFamily, optional
        The denser plant set of the sampled check (default ``family``).
    check_frequency_rad_s : array_like, optional
        Dense check grid (default 400 log-spaced points around the design set).
    corner_range_rad_s : (float, float)
        Range of every searched pole, zero and natural frequency (for a sampled design
        capped at the Nyquist frequency).
    margin_db : float
        Clearance demanded from every bound, dB.
    tracking_slack_fraction : float
        Fraction of the tracking spread (dB) left to the prefilter.
    max_rounds : int
        Cutting-plane rounds of each start.
    seed : int
        Seed of the first start (start i uses ``seed + 7919 i``).
    maxiter : int
        Generations of each start's global search (the later rounds polish locally).
    restarts : int
        Independent starts; they cycle through :func:`limiting_cases`.
    box : UncertainPlant, optional
        The parameter box: the check is then the worst case over all of it.
    sampling : Sampling, optional
        The controller will run sampled: the search and the check shape the
        sampled loop (design and check frequencies below Nyquist only).
    noise_band_rad_s : (float, float), optional
        The band of the noise-band gain; default from the nominal crossover to the
        Nyquist frequency (sampled) or two decades above crossover.
    cost : {"noise_band", "high_frequency_gain"}
        What is minimised: the controller's peak gain over the noise band, or the
        classic |lim s^r C| (the QFT literature's measure, for comparing with it).
    warm_start : Zpk, optional
        A controller of this structure designed for a nearby problem (the previous
        candidate of a co-design): the search polishes its corners and runs the cutting
        planes from there, and falls back to the whole search only if that does not
        pass the check. ``starts`` then holds the one polished cost.
    workers : int
        Processes for the starts.
    verbose : bool
        Print one line per round.

    Returns
    -------
    AutoDesign
        The best start, with every start's gain and verdict in ``starts``.
    """
    from hydrosize.executors import make_executor

    start = time.perf_counter()
    check_family = check_family or family
    freqs = np.sort(np.asarray(design_frequency_rad_s, dtype=float))
    if check_frequency_rad_s is None:
        check_frequency_rad_s = np.geomspace(freqs.min() / 10, freqs.max() * 10, 400)
    if sampling is not None:
        freqs = freqs[freqs < sampling.nyquist_rad_s * 0.98]
        # A sampled controller has nothing above Nyquist to shape: no corner there either.
        low, high = corner_range_rad_s
        corner_range_rad_s = (low, max(min(high, sampling.nyquist_rad_s), low * 10))
    check = _Checker(requirements, tracking, check_family, np.asarray(check_frequency_rad_s, dtype=float), box,
                     sampling, tracking_slack_fraction)
    if cost not in ("noise_band", "high_frequency_gain"):
        raise ValueError(f"cost must be 'noise_band' or 'high_frequency_gain', not {cost!r}")
    noise = NoiseCost.build(family, freqs, sampling, noise_band_rad_s, enabled=cost == "noise_band")
    problem = _Problem(family, freqs, list(requirements), tracking, structure, check, tuple(corner_range_rad_s),
                       margin_db, tracking_slack_fraction, max_rounds, maxiter, sampling, noise, verbose)
    seeds = [seed + 7919 * i for i in range(restarts)]
    if warm_start is not None:
        # A design one small change away (a co-design's next candidate): polish it and run its
        # cutting planes; only if that fails, the whole search.
        warm = problem.warm(warm_start, seed)
        if warm is not None and warm.converged:
            warm.wall_time_s = time.perf_counter() - start
            return warm
    executor = make_executor(min(workers, restarts))
    try:
        cases = limiting_cases(structure, problem.box)
        firsts = executor.map(_first, [(problem, s, cases[i % len(cases)]) for i, s in enumerate(seeds)])
        # Cutting planes from the best start and from the best of another basin (> 0.5 dB apart).
        order = np.argsort([f[0] for f in firsts])
        chosen = [int(order[0])]
        for i in order[1:]:
            if firsts[i][0] > firsts[chosen[0]][0] + 0.5 and _feasible(firsts[i][0]):
                chosen.append(int(i))
                break
        results = executor.map(_refine, [(problem, firsts[i][1], seeds[i], cases[i % len(cases)]) for i in chosen])
    finally:
        executor.close()
    passed = [r for r in results if r.converged]
    best = min(passed or results, key=lambda r: r.cost_db)
    best.starts = [float(f[0]) for f in firsts]
    best.wall_time_s = time.perf_counter() - start
    return best
