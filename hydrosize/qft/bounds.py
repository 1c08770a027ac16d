"""Exact QFT bounds on the Nichols plane.

At each design frequency and each phase phi of the nominal loop L_0 = G P_0,
every spec and every plant gives a quadratic inequality in m = |L_0|
(Chait & Yaniv 1993; ``docs/qft.md``). A plant i sees L_i = m r_i e^{j psi_i}
with r_i = |P_i/P_0| and psi_i = phi + angle(P_i/P_0). The forbidden set of m
for one plant is where q(m) = A m^2 + B m + C > 0: up to two intervals, found
from the roots. The bound at (w, phi) is the union over plants (and over
specs for the composite bound): merged here with one sort per (w, phi), all
vectorised over frequencies x phases x plants.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from hydrosize.qft.requirements import KINDS, Requirement, Tracking
from hydrosize.qft.templates import Template

__all__ = ["DEFAULT_PHASE_DEG", "Bound", "BoundSet", "compute_bounds", "MarginEvaluator", "merge_intervals",
           "quadratic_forbidden", "tracking_points"]

DEFAULT_PHASE_DEG = np.arange(-360.0, 0.0 + 1e-9, 1.0)


def quadratic_forbidden(A, B, C):
    """The set of m > 0 where A m^2 + B m + C > 0, as two intervals.

    Parameters
    ----------
    A, B, C : ndarray
        Coefficients, broadcast together.

    Returns
    -------
    lo1, hi1, lo2, hi2 : ndarray
        Two forbidden intervals (lo, hi) in linear m, 0 <= lo < hi <= inf;
        an empty interval is (nan, nan).
    """
    A, B, C = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (A, B, C)))
    disc = B * B - 4 * A * C
    real = disc > 0
    sq = np.sqrt(np.where(real, disc, 0.0))
    # Numerically stable roots: q = -(B + sign(B) sqrt(disc))/2, roots q/A and C/q.
    q = -0.5 * (B + np.copysign(sq, B))
    with np.errstate(divide="ignore", invalid="ignore"):
        ra = q / A
        rb = C / q
    r1, r2 = np.fmin(ra, rb), np.fmax(ra, rb)
    if np.all(A < 0):
        # The usual QFT case (W > 1, delta > 1): forbidden strictly between the roots.
        keep = real & (r2 > 0)
        lo1 = np.where(keep, np.maximum(r1, 0.0), np.nan)
        hi1 = np.where(keep, r2, np.nan)
        nan = np.full(A.shape, np.nan)
        return lo1, hi1, nan, nan.copy()
    return _quadratic_general(A, B, C, real, r1, r2)


def _quadratic_general(A, B, C, real, r1, r2):
    scale = np.abs(B) + np.abs(C) + np.abs(A)
    tiny = np.abs(A) <= 1e-13 * np.where(scale > 0, scale, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        lin = -C / B
    nan = np.full(A.shape, np.nan)
    inf = np.full(A.shape, np.inf)
    zero = np.zeros(A.shape)
    lo1, hi1, lo2, hi2 = nan.copy(), nan.copy(), nan.copy(), nan.copy()
    pos, neg = (A > 0) & ~tiny, (A < 0) & ~tiny
    # A > 0, no real roots: q > 0 for every m.
    everything = (pos & ~real) | (tiny & (B == 0) & (C > 0))
    lo1, hi1 = np.where(everything, zero, lo1), np.where(everything, inf, hi1)
    # A > 0, real roots: outside [r1, r2].
    below = pos & real & (r1 > 0)
    lo1, hi1 = np.where(below, zero, lo1), np.where(below, r1, hi1)
    above = pos & real
    lo2, hi2 = np.where(above, np.maximum(r2, 0), lo2), np.where(above, inf, hi2)
    # A < 0, real roots: inside (r1, r2).
    inside = neg & real & (r2 > 0)
    lo1, hi1 = np.where(inside, np.maximum(r1, 0), lo1), np.where(inside, r2, hi1)
    # A = 0: B m + C > 0.
    up = tiny & (B > 0)
    lo1, hi1 = np.where(up, np.maximum(lin, 0), lo1), np.where(up, inf, hi1)
    down = tiny & (B < 0) & (lin > 0)
    lo1, hi1 = np.where(down, zero, lo1), np.where(down, lin, hi1)
    empty1 = ~(hi1 > lo1)
    empty2 = ~(hi2 > lo2)
    lo1, hi1 = np.where(empty1, np.nan, lo1), np.where(empty1, np.nan, hi1)
    lo2, hi2 = np.where(empty2, np.nan, lo2), np.where(empty2, np.nan, hi2)
    return lo1, hi1, lo2, hi2


def merge_intervals(lo, hi):
    """Union of intervals along the last axis.

    Parameters
    ----------
    lo, hi : ndarray, shape (..., N)
        Interval ends; (nan, nan) marks an unused slot.

    Returns
    -------
    lo, hi : ndarray, shape (..., G)
        Disjoint, increasing intervals, nan-padded; G >= 1.
    """
    valid = ~np.isnan(lo)
    lo_s = np.where(valid, lo, np.inf)
    order = np.argsort(lo_s, axis=-1)
    lo_s = np.take_along_axis(lo_s, order, axis=-1)
    hi_s = np.take_along_axis(np.where(valid, hi, -np.inf), order, axis=-1)
    valid_s = np.take_along_axis(valid, order, axis=-1)
    run = np.maximum.accumulate(hi_s, axis=-1)
    prev = np.concatenate([np.full(run.shape[:-1] + (1,), -np.inf), run[..., :-1]], axis=-1)
    start = valid_s & (lo_s > prev)
    nxt = np.concatenate([start[..., 1:] | ~valid_s[..., 1:], np.ones(start.shape[:-1] + (1,), bool)], axis=-1)
    end = valid_s & nxt
    groups = max(int(start.sum(axis=-1).max(initial=0)), 1)
    gid = np.cumsum(start, axis=-1) - 1
    out_lo = np.full(lo.shape[:-1] + (groups + 1,), np.nan)
    out_hi = np.full(lo.shape[:-1] + (groups + 1,), np.nan)
    np.put_along_axis(out_lo, np.where(start, gid, groups), lo_s, axis=-1)
    np.put_along_axis(out_hi, np.where(end, gid, groups), run, axis=-1)
    # The dump slot (index ``groups``) took every non-start/non-end write.
    return out_lo[..., :groups], out_hi[..., :groups]


def _to_db(x):
    with np.errstate(divide="ignore"):
        return 20 * np.log10(x)


@dataclass
class Bound:
    """Forbidden regions of |L_0| at each (design frequency, phase).

    Attributes
    ----------
    name : str
        The spec (``composite`` for the union of all).
    frequency_rad_s : ndarray, shape (K,)
    phase_deg : ndarray, shape (K, J)
        Nominal-loop phases at which the bound was computed.
    low_db, high_db : ndarray, shape (K, J, G)
        Forbidden intervals (low_db, high_db) of 20 log10 |L_0|, nan-padded;
        -inf / +inf for a one-sided bound.
    """

    name: str
    frequency_rad_s: np.ndarray
    phase_deg: np.ndarray
    low_db: np.ndarray
    high_db: np.ndarray

    def margin_db(self, magnitude_db) -> np.ndarray:
        """Signed distance of |L_0| from the bound at each (k, j).

        Parameters
        ----------
        magnitude_db : array_like, shape (K, J) or broadcastable
            Nominal-loop magnitude at the bound's phases.

        Returns
        -------
        ndarray, shape (K, J)
            Positive: dB to the nearest forbidden interval (inf if none);
            negative: dB the loop must move to leave the interval it is in.
        """
        m = np.asarray(magnitude_db, dtype=float)[..., None]
        lo, hi = self.low_db, self.high_db
        with np.errstate(invalid="ignore"):
            outside = np.where(m <= lo, lo - m, np.where(m >= hi, m - hi, -np.minimum(m - lo, hi - m)))
        outside = np.where(np.isnan(lo), np.inf, outside)
        return outside.min(axis=-1)


@dataclass
class BoundSet:
    """Every spec's bound and their union.

    Attributes
    ----------
    per_spec : dict of str -> Bound
    composite : Bound
    """

    per_spec: dict
    composite: Bound


def _phase_grid(phase_deg, k):
    phi = DEFAULT_PHASE_DEG if phase_deg is None else np.asarray(phase_deg, dtype=float)
    if phi.ndim == 1:
        phi = np.broadcast_to(phi, (k, phi.size))
    return np.asarray(phi, dtype=float)


def _spec_coefficients(kind, weight, r, c, plant_mag):
    """A, B, C of the per-plant inequality q(m) <= 0 (allowed) for one spec.

    weight: (K, 1, 1) linear; r, c: (K, J, n); plant_mag: (K, 1, n) = |P_i|.
    """
    numerator = KINDS[kind]
    if numerator == "G":    # |G S| = |T| / |P|
        weight = weight * plant_mag
    elif numerator == "P":  # |P S| = |S| |P|
        weight = weight / plant_mag
    w2 = weight * weight
    if numerator in ("L", "G"):
        # |L|^2 <= W^2 |1+L|^2
        return (1 - w2) * r * r, -2 * w2 * r * c, -w2 + 0 * r
    # |1/(1+L)| <= W: 1 <= W^2 |1+L|^2
    return -w2 * r * r, -2 * w2 * r * c, (1 - w2) + 0 * r


def _pieces_to_bound(name, template, phi, parts):
    lo = np.concatenate([p[0] for p in parts], axis=-1)
    hi = np.concatenate([p[1] for p in parts], axis=-1)
    lo_m, hi_m = merge_intervals(lo, hi)
    # The union is associative: the composite merges the merged per-spec sets.
    return Bound(name, template.frequency_rad_s, phi, _to_db(lo_m), _to_db(hi_m)), (lo_m, hi_m)


def tracking_points(template: Template, layers: int = 3, all_below: int = 120) -> list:
    """Indices of the template points used for the tracking bound, per frequency.

    A template of at most ``all_below`` points is used whole: the bound is then
    exact over all ordered pairs. A larger one keeps the points of its outer
    ``layers`` convex hulls in (phase, dB), where the extremes of |T_i| lie in
    practice (not guaranteed: the analysis checks every plant).

    Parameters
    ----------
    template : Template
    layers : int
        Convex-hull layers peeled off.
    all_below : int
        Use every point when the template is this small.

    Returns
    -------
    list of ndarray of int
        One index array per design frequency.
    """
    from scipy.spatial import ConvexHull, QhullError

    ratio = template.ratio()
    out = []
    for k in range(ratio.shape[0]):
        n = ratio.shape[1]
        if n <= all_below:
            out.append(np.arange(n))
            continue
        xy = np.column_stack([np.degrees(np.angle(ratio[k])), _to_db(np.abs(ratio[k]))])
        remaining = np.arange(n)
        keep = []
        for _ in range(layers):
            if remaining.size < 4:
                keep.extend(remaining.tolist())
                remaining = remaining[:0]
                break
            try:
                hull = ConvexHull(xy[remaining])
            except QhullError:
                keep.extend(remaining.tolist())
                remaining = remaining[:0]
                break
            keep.extend(remaining[hull.vertices].tolist())
            remaining = np.delete(remaining, hull.vertices)
        out.append(np.unique(keep))
    return out


def _tracking_intervals(r, c, delta2):
    """Merged forbidden intervals of the tracking spread at one frequency.

    r: (s,) |P_i/P_0|; c: (J, s) cos(psi_i); delta2: allowed spread squared, linear.
    """
    ri, rk = r[None, :, None], r[None, None, :]
    ci, ck = c[:, :, None], c[:, None, :]
    # r_i^2 |1 + L_k|^2 <= delta^2 r_k^2 |1 + L_i|^2 for every ordered pair (i, k).
    A = ri * ri * rk * rk * (1 - delta2)
    B = 2 * ri * rk * (ri * ck - delta2 * rk * ci)
    C = ri * ri - delta2 * rk * rk
    lo1, hi1, lo2, hi2 = quadratic_forbidden(A, B, C)
    shape = (c.shape[0], r.size * r.size)
    if np.isnan(lo2).all():
        return merge_intervals(lo1.reshape(shape), hi1.reshape(shape))
    return merge_intervals(np.concatenate([lo1.reshape(shape), lo2.reshape(shape)], axis=-1),
                           np.concatenate([hi1.reshape(shape), hi2.reshape(shape)], axis=-1))


def compute_bounds(template: Template, requirements: Sequence[Requirement],
                   tracking: Optional[Tracking] = None, phase_deg=None,
                   tracking_slack_fraction: float = 0.0, tracking_index=None) -> BoundSet:
    """Bounds of every spec and the composite bound, exact for the template.

    Parameters
    ----------
    template : Template
        Plants at the design frequencies.
    requirements : sequence of Requirement
        Closed-loop magnitude specs.
    tracking : Tracking, optional
        Tracking spec; its bound keeps max|T_i|/min|T_k| <= |T_U|/|T_L| (in dB,
        reduced by ``tracking_slack_fraction`` to leave the prefilter room).
    phase_deg : array_like, shape (J,) or (K, J), optional
        Nominal-loop phases; default -360..0 degrees every degree.
    tracking_slack_fraction : float
        Fraction of the allowed spread (dB) kept back for the prefilter.
    tracking_index : list of ndarray, optional
        Template points for the tracking pairs (default :func:`tracking_points`).

    Returns
    -------
    BoundSet
    """
    K, n = template.response.shape
    phi = _phase_grid(phase_deg, K)
    ratio = template.ratio()
    r_all = np.abs(ratio)
    theta = np.angle(ratio)
    psi = np.radians(phi)[:, :, None] + theta[:, None, :]
    c_all = np.cos(psi)
    r = r_all[:, None, :]
    plant_mag = np.abs(template.response)[:, None, :]
    per_spec, all_parts = {}, []
    for req in requirements:
        weight = req.weight.magnitude(template.frequency_rad_s)[:, None, None]
        A, B, C = _spec_coefficients(req.kind, weight, r, c_all, plant_mag)
        lo1, hi1, lo2, hi2 = quadratic_forbidden(A, B, C)
        off = ~req.applies(template.frequency_rad_s)
        used = np.isnan(lo2).all()
        lo = lo1 if used else np.concatenate([lo1, lo2], axis=-1)
        hi = hi1 if used else np.concatenate([hi1, hi2], axis=-1)
        lo[off], hi[off] = np.nan, np.nan
        name = req.name if req.name not in per_spec else f"{req.name}_{len(per_spec)}"
        per_spec[name], parts = _pieces_to_bound(name, template, phi, [(lo, hi)])
        all_parts.append(parts)
    if tracking is not None:
        on = tracking.applies(template.frequency_rad_s)
        delta_db = tracking.spread_db(template.frequency_rad_s) * (1 - tracking_slack_fraction)
        index = tracking_index if tracking_index is not None else tracking_points(template)
        # One frequency at a time: the pairs make (J, s^2) arrays.
        merged = [_tracking_intervals(r_all[k, index[k]], c_all[k][:, index[k]], 10 ** (delta_db[k] / 10))
                  if on[k] else (np.full((phi.shape[1], 1), np.nan),) * 2 for k in range(K)]
        width = max(m[0].shape[-1] for m in merged)
        pad = (lambda a: np.pad(a, ((0, 0), (0, width - a.shape[-1])), constant_values=np.nan))
        lo = np.stack([pad(m[0]) for m in merged])
        hi = np.stack([pad(m[1]) for m in merged])
        per_spec["tracking"], parts = _pieces_to_bound("tracking", template, phi, [(lo, hi)])
        all_parts.append(parts)
    if not all_parts:
        raise ValueError("no spec to bound")
    composite, _ = _pieces_to_bound("composite", template, phi, all_parts)
    return BoundSet(per_spec, composite)


class MarginEvaluator:
    """What every spec's bound at the design frequencies needs that does not depend on the
    controller, computed once per template and packed for the gain search's compiled kernel
    (``hydrosize.qft.loopshaping``): the template relative to the nominal, each spec's
    squared weight and where it applies, the allowed tracking spread.

    Parameters
    ----------
    template : Template
    requirements : sequence of Requirement
    tracking : Tracking or None
    tracking_slack_fraction : float
    """

    def __init__(self, template: Template, requirements: Sequence[Requirement], tracking: Optional[Tracking],
                 tracking_slack_fraction: float = 0.0):
        w = template.frequency_rad_s
        self.template = template
        self.ratio = template.ratio()
        self.r = np.abs(self.ratio)
        self.theta = np.angle(self.ratio)
        plant_mag = np.abs(template.response)
        self.specs = []
        for req in requirements:
            weight = req.weight.magnitude(w)[:, None]
            numerator = KINDS[req.kind]
            if numerator == "G":
                weight = weight * plant_mag
            elif numerator == "P":
                weight = weight / plant_mag
            kind = "t" if numerator in ("L", "G") else "s"
            self.specs.append((req.name, kind, weight * weight, req.applies(w)))
        self.tracking_on = None
        if tracking is not None:
            self.tracking_on = tracking.applies(w)
            self.delta_db = tracking.spread_db(w) * (1 - tracking_slack_fraction)
        # Packed for the compiled kernel.
        K, n = self.r.shape
        self._names = [name for name, *_ in self.specs]
        self._kinds = np.array([0 if kind == "t" else 1 for _, kind, _, _ in self.specs], dtype=np.int64)
        self._w2 = np.array([np.broadcast_to(w2, (K, n)) for _, _, w2, _ in self.specs]).reshape(-1, K, n)
        self._on = np.array([on for *_, on in self.specs], dtype=np.bool_).reshape(-1, K)
        self._tracking_on = (np.zeros(K, dtype=np.bool_) if self.tracking_on is None
                             else self.tracking_on.astype(np.bool_))
        self._delta_db = np.zeros(K) if tracking is None else np.asarray(self.delta_db, dtype=float)
