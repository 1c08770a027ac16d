"""Prefilter: place every plant's |F T_i| between |T_L| and |T_U| over the band.

At each frequency the loop fixes the closed-loop magnitudes |T_i|; any F with
|T_L|/min|T_i| <= |F| <= |T_U|/max|T_i| works there (qft-notes.md). The
automatic prefilter searches a fixed structure (default: two real poles and
one real zero) for the largest worst-case margin, measured in dB and
normalised by half the width of that window.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize

from hydrosize.qft.requirements import Tracking
from hydrosize.lti import Zpk

__all__ = ["RETRIES_WHEN_OUTSIDE", "design_prefilter", "prefilter_window", "PrefilterDesign",
           "PrefilterWindow"]


# Further seeds of the prefilter search when the first leaves F outside the window.
RETRIES_WHEN_OUTSIDE = 3


def _db(x):
    return 20 * np.log10(np.abs(x))


@dataclass
class PrefilterWindow:
    """Where |F| must lie at each band frequency.

    Attributes
    ----------
    frequency_rad_s : ndarray
    lower_db, upper_db : ndarray
        |T_L|/min|T_i| and |T_U|/max|T_i|, dB.
    """

    frequency_rad_s: np.ndarray
    lower_db: np.ndarray
    upper_db: np.ndarray

    @property
    def feasible(self) -> bool:
        """True if the window is open at every frequency (upper >= lower)."""
        return bool(np.all(self.upper_db >= self.lower_db))


def prefilter_window(tracking: Tracking, frequency_rad_s, closed_loop_response) -> PrefilterWindow:
    """The window for |F| from the family's closed-loop responses.

    Parameters
    ----------
    tracking : Tracking
    frequency_rad_s : ndarray, shape (m,)
        Band frequencies.
    closed_loop_response : ndarray, shape (n, m)
        T_i(jw) = L_i/(1 + L_i).

    Returns
    -------
    PrefilterWindow
    """
    t_db = _db(closed_loop_response)
    w = np.asarray(frequency_rad_s, dtype=float)
    return PrefilterWindow(w, _db(tracking.lower(w)) - t_db.min(axis=0), _db(tracking.upper(w)) - t_db.max(axis=0))


@dataclass
class PrefilterDesign:
    """The automatic prefilter.

    Attributes
    ----------
    prefilter : Zpk
    window : PrefilterWindow
    worst_margin_db : float
        Smallest distance of |F| inside the window over the band (negative: outside).
    """

    prefilter: Zpk
    window: PrefilterWindow
    worst_margin_db: float


def design_prefilter(window: PrefilterWindow, zeros: int = 1, poles: int = 2,
                     corner_range_rad_s=(1e-2, 1e4), seed: int = 0, dc_gain=None,
                     warm_start=None) -> PrefilterDesign:
    """Search F = g prod(s/z+1)/prod(s/p+1) to sit inside the window.

    Parameters
    ----------
    window : PrefilterWindow
    zeros, poles : int
        Real zeros and poles of F.
    corner_range_rad_s : (float, float)
        Range of the corners.
    seed : int
        Seed of the global search.
    dc_gain : float, optional
        Hold F(0) = g at this value (the corners alone are searched); None
        searches g too.
    warm_start : Zpk, optional
        A prefilter of this structure for a nearby window (a co-design's previous
        candidate): Nelder-Mead from it, kept if it puts F inside the window; the
        global search only otherwise.

    Returns
    -------
    PrefilterDesign
    """
    w = window.frequency_rad_s
    half = np.maximum(0.5 * (window.upper_db - window.lower_db), 1e-6)
    lo, hi = np.log10(corner_range_rad_s)
    centre = 0.5 * (window.upper_db + window.lower_db)
    gain_box = (float(np.min(centre)) / 20 - 2, float(np.max(centre)) / 20 + 2)
    box = ([] if dc_gain is not None else [gain_box]) + [(lo, hi)] * (zeros + poles)
    if not box:  # nothing to search: F is the constant dc_gain
        f = Zpk(float(dc_gain))
        f_db = _db(f.response(w))
        return PrefilterDesign(f, window, float(np.min(np.minimum(window.upper_db - f_db, f_db - window.lower_db))))

    def make(x):
        if dc_gain is not None:
            return Zpk(float(dc_gain), tuple(sorted(10 ** x[:zeros])), tuple(sorted(10 ** x[zeros:])))
        return Zpk(float(10 ** x[0]), tuple(sorted(10 ** x[1:1 + zeros])), tuple(sorted(10 ** x[1 + zeros:])))

    log_w2 = np.log10(w)[:, None] * 2

    def score(x):
        # |F| of real corners in closed form, for one point (shape (N,)) or, as differential
        # evolution's vectorised call passes them, a population (shape (N, S)): one numpy call
        # a generation, not one Zpk a member.
        x = np.asarray(x, dtype=float)
        members = x.reshape(x.shape[0], -1)
        gain_db = np.full(members.shape[1], 20 * np.log10(dc_gain)) if dc_gain is not None else 20 * members[0]
        corners = members[0 if dc_gain is not None else 1:]
        rise = 10 * np.log10(1 + 10 ** (log_w2[:, :, None] - 2 * corners[None, :zeros, :])).sum(axis=1)
        fall = 10 * np.log10(1 + 10 ** (log_w2[:, :, None] - 2 * corners[None, zeros:, :])).sum(axis=1)
        f_db = gain_db[None, :] + rise - fall
        margin = np.minimum(window.upper_db[:, None] - f_db, f_db - window.lower_db[:, None])
        worst = -np.min(margin / half[:, None], axis=0)
        return worst if x.ndim > 1 else float(worst[0])

    if warm_start is not None and (len(warm_start.zeros_rad_s), len(warm_start.poles_rad_s)) == (zeros, poles):
        x0 = np.log10(np.r_[warm_start.zeros_rad_s, warm_start.poles_rad_s])
        if dc_gain is None:
            x0 = np.r_[np.log10(abs(warm_start.gain)), x0]
        x0 = np.clip(x0, [b[0] for b in box], [b[1] for b in box])
        local = optimize.minimize(score, x0, method="Nelder-Mead", bounds=box,
                                  options={"xatol": 1e-8, "fatol": 1e-10, "maxfev": 4000})
        if local.fun <= 0:
            return _design(make(local.x), window)
    best = None
    # The window can be a narrow valley (a lead pair just below the band when F(0) is held): a
    # search that misses it is retried from other seeds, deterministically, up to four in all.
    for attempt in range(RETRIES_WHEN_OUTSIDE + 1):
        result = optimize.differential_evolution(score, box, seed=seed + attempt, maxiter=200, popsize=15,
                                                 tol=1e-10, polish=False, init="sobol", vectorized=True,
                                                 updating="deferred")
        local = optimize.minimize(score, result.x, method="Nelder-Mead", bounds=box,
                                  options={"xatol": 1e-8, "fatol": 1e-10, "maxfev": 4000})
        x = local.x if local.fun <= result.fun else result.x
        if best is None or score(x) < score(best):
            best = x
        if score(best) <= 0:  # inside the window everywhere
            break
    return _design(make(best), window)


def _design(f: Zpk, window: PrefilterWindow) -> PrefilterDesign:
    f_db = _db(f.response(window.frequency_rad_s))
    worst = float(np.min(np.minimum(window.upper_db - f_db, f_db - window.lower_db)))
    return PrefilterDesign(f, window, worst)
