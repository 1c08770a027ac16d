"""The controller's gain where sensor noise reaches the pump command.

Above the loop's crossover feedback no longer rejects anything, and a velocity
sensor's noise passes through the controller to the command almost unchanged
by the loop (S ≈ 1): the command's noise is ``|C|`` times the sensor's. So the
cost of a design is the controller's largest gain over the band from the
nominal crossover to the highest frequency the command carries: the Nyquist
frequency of a sampled controller (C(z) on the unit circle), or two decades
above crossover for a continuous one, unless the spec states the band
(``qft.noise_band_rad_s``). The classic high-frequency gain ``|lim s^r C|``
says nothing of this: a zero pushed past the band lowers it by the zero's
corner while the gain inside the band stays.

One compiled kernel (:func:`band_peak_db`) serves the automatic search (the
cost of each candidate, :mod:`hydrosize.qft.loopshaping`) and the analysis
(:func:`noise_band_gain`), so the number reported is the number minimised.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numba
import numpy as np

__all__ = ["band_peak_db", "CONTINUOUS_BAND_DECADES", "noise_band", "noise_band_gain", "NoiseBandGain", "noise_grid"]

# A continuous controller without a stated band: the band runs this many decades above crossover.
CONTINUOUS_BAND_DECADES = 2.0

# Grid points per decade of the band's grid (peaks of a real-corner controller are broad).
POINTS_PER_DECADE = 24


@dataclass(frozen=True)
class NoiseBandGain:
    """The controller's peak gain over the noise band.

    Attributes
    ----------
    gain_db : float
        max |C| over the band, dB (|C(e^{jwT})| for a sampled controller).
    frequency_rad_s : float
        Where the peak is, rad/s.
    band_rad_s : (float, float)
        The band, rad/s: from the nominal crossover (or the stated low end) to its top.
    """

    gain_db: float
    frequency_rad_s: float
    band_rad_s: tuple

    def describe(self) -> str:
        """One phrase: ``noise-band gain 62.3 dB (at 3141 rad/s; band 108-3142 rad/s)``, or that
        there is none (a loop that does not cross 0 dB where it is measured)."""
        lo, hi = self.band_rad_s
        if not np.isfinite(self.gain_db):
            return "noise-band gain: none (the nominal loop does not cross 0 dB below the band's top)"
        return (f"noise-band gain {self.gain_db:.1f} dB (at {self.frequency_rad_s:.4g} rad/s; band "
                f"{lo:.4g}-{hi:.4g} rad/s)")


@numba.njit(cache=True)
def _interp(logw, values, at):
    """``values`` linear in log frequency at ``at`` (log10 rad/s), clamped to the grid."""
    n = logw.size
    if at <= logw[0]:
        return values[0]
    if at >= logw[n - 1]:
        return values[n - 1]
    k = np.searchsorted(logw, at) - 1
    t = (at - logw[k]) / (logw[k + 1] - logw[k])
    return values[k] + t * (values[k + 1] - values[k])


@numba.njit(cache=True)
def band_peak_db(logw, loop_db, shape_db, log_gain, low_log_w, band_decades):
    """The peak of ``20 log_gain + shape_db`` over the noise band: (dB, and log10 rad/s of
    the peak, of the band's low end and of its high end).

    Parameters
    ----------
    logw : ndarray, shape (m,)
        log10 of the grid's frequencies (rad/s), increasing.
    loop_db, shape_db : ndarray, shape (m,)
        The nominal loop and the controller at unit gain, dB.
    log_gain : float
        log10 of the controller's gain.
    low_log_w : float
        log10 of the band's low end; NaN: the nominal loop's last 0 dB crossing (the
        grid's start if the loop is below 0 dB there, its end if it never falls below).
    band_decades : float
        The band's width above its low end, decades; NaN: to the grid's end.

    Both ends are interpolated linearly in log frequency, so the peak moves smoothly
    with the gain (the search's Nelder-Mead needs a continuous cost).
    """
    n = logw.size
    lift = 20.0 * log_gain
    low = low_log_w
    if np.isnan(low):
        low = logw[0]
        for k in range(n - 1, -1, -1):
            if loop_db[k] + lift >= 0.0:
                if k == n - 1:
                    low = logw[k]
                else:
                    a, b = loop_db[k] + lift, loop_db[k + 1] + lift
                    low = logw[k] + (logw[k + 1] - logw[k]) * a / (a - b)
                break
    high = logw[n - 1] if np.isnan(band_decades) else min(low + band_decades, logw[n - 1])
    best = _interp(logw, shape_db, low)
    at = low
    end = _interp(logw, shape_db, high)
    if end > best:
        best, at = end, high
    for k in range(n):
        if low < logw[k] < high and shape_db[k] > best:
            best, at = shape_db[k], logw[k]
    return best + lift, at, low, high


def noise_grid(low_rad_s: float, high_rad_s: float) -> np.ndarray:
    """Log-spaced frequencies, :data:`POINTS_PER_DECADE` a decade, both ends included.

    Parameters
    ----------
    low_rad_s, high_rad_s : float
        The grid's ends, rad/s.
    """
    decades = max(np.log10(high_rad_s / low_rad_s), 1e-3)
    return np.geomspace(low_rad_s, high_rad_s, int(np.ceil(decades * POINTS_PER_DECADE)) + 1)


def noise_band(crossover_rad_s: float, sample_time_s: Optional[float] = None, stated_rad_s=None) -> tuple:
    """The band where sensor noise reaches the command, rad/s.

    Parameters
    ----------
    crossover_rad_s : float
        The nominal loop's crossover (last 0 dB crossing), rad/s.
    sample_time_s : float, optional
        The controller runs sampled: the band ends at the Nyquist frequency pi/T.
    stated_rad_s : (float, float), optional
        The band stated in the spec (``qft.noise_band_rad_s``): returned as it is.

    Returns
    -------
    (float, float)
        Low and high end, rad/s: crossover to Nyquist, or to
        :data:`CONTINUOUS_BAND_DECADES` decades above crossover.
    """
    if stated_rad_s is not None:
        return float(stated_rad_s[0]), float(stated_rad_s[1])
    if sample_time_s is not None:
        nyquist = np.pi / sample_time_s
        return float(min(crossover_rad_s, nyquist)), float(nyquist)
    return float(crossover_rad_s), float(crossover_rad_s * 10 ** CONTINUOUS_BAND_DECADES)


def noise_band_gain(controller_response: Callable, band_rad_s) -> NoiseBandGain:
    """The controller's peak gain over ``band_rad_s``.

    Parameters
    ----------
    controller_response : callable
        ``w -> C`` at frequencies ``w`` (rad/s): ``Zpk.response`` or, for a sampled
        controller, ``DiscreteFilter.response`` (C(e^{jwT})).
    band_rad_s : (float, float)
        The band (:func:`noise_band`), rad/s.

    Returns
    -------
    NoiseBandGain
    """
    lo, hi = (float(v) for v in band_rad_s)
    if not 0 < lo <= hi or not np.isfinite(hi):
        raise ValueError(f"noise band must be 0 < low <= high < inf rad/s, not ({lo}, {hi})")
    w = noise_grid(lo, hi) if hi > lo else np.array([lo, lo * (1 + 1e-9)])
    with np.errstate(divide="ignore"):
        shape_db = 20 * np.log10(np.abs(controller_response(w)))
    peak_db, at, _, _ = band_peak_db(np.log10(w), np.zeros(w.size), shape_db, 0.0, np.log10(lo), np.nan)
    return NoiseBandGain(float(peak_db), float(10 ** at), (lo, hi))
