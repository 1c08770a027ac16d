"""Limit cycles found in the records and in the simulations, so the fit leaves them out itself.

A valve that limit-cycles (30-90 Hz on the synthetic rigs) puts energy in a band
the pump's command never drives. No model follows such a cycle's phase, and its
mean and its ending shift by jumps as the parameters move, so the cost is a
staircase there (docs/calibrate.md). :func:`cycle_windows` finds the stretches
where a channel's energy above :func:`cycle_band_hz` stands :data:`CYCLE_RATIO`
times above the record's own floor for at least :data:`MIN_CYCLE_S`; the fit
then leaves them out as it does an ``exclude_s`` window. The same test runs on
the simulation (noise-free), against the measured floor of the same channel,
so a cycle the model has and the rig has not is left out too, and reported.

>>> import numpy as np
>>> t = np.arange(0, 4, 0.005)
>>> rng = np.random.default_rng(0)
>>> v = 1e-3 * rng.standard_normal(t.size) + np.where((t > 1.5) & (t < 2.5), 0.02 * np.sin(2 * np.pi * 40 * t), 0)
>>> [tuple(round(e, 1) for e in w) for w in cycle_windows(t, {"v": v}, band_hz=20.0)]
[(1.4, 2.6)]

(The moving RMS widens a window by half its span, :data:`RMS_WINDOW_S`, on either side.)
"""
from __future__ import annotations

import numpy as np

from hydrosize.sim.filters import butterworth_sos, sosfiltfilt

__all__ = ["CYCLE_BAND_FACTOR", "CYCLE_BAND_HZ", "CYCLE_RATIO", "MIN_CYCLE_S", "RMS_WINDOW_S", "cycle_band_hz",
           "cycle_windows", "find_model_cycles", "find_record_cycles", "high_band_floor", "merge_windows"]

#: A cycle's band starts at this multiple of the fit's band limit (the chirps of the rigs reach 6.4 Hz,
#: the band limit is 5 Hz, the cycles are at 30-90 Hz).
CYCLE_BAND_FACTOR = 4.0
#: The band's start when every sample is compared (no band limit), Hz.
CYCLE_BAND_HZ = 20.0
#: A stretch cycles where a channel's RMS in the band is this many times its floor. On the synthetic rigs a
#: chirp's valve chatter reaches 2.5 times the noise's, the multistep's cycle 18-30 times.
CYCLE_RATIO = 5.0
#: Shorter stretches (beyond the moving RMS's span) are transients (a valve opening, the oil ringing), s.
MIN_CYCLE_S = 0.2
#: The moving RMS is over this long, s; stretches closer than this are one.
RMS_WINDOW_S = 0.25


def cycle_band_hz(bandwidth_hz, sample_rate_hz: float):
    """Where a cycle's band starts for a fit of band limit ``bandwidth_hz``; None when that is
    not below 0.8 of the Nyquist frequency (the records are too slow to show a cycle).

    Parameters
    ----------
    bandwidth_hz : float or None
        The fit's band limit (None: every sample compared, the band starts at :data:`CYCLE_BAND_HZ`).
    sample_rate_hz : float
        The record's rate.
    """
    band = CYCLE_BAND_HZ if bandwidth_hz is None else CYCLE_BAND_FACTOR * float(bandwidth_hz)
    return band if band < 0.4 * sample_rate_hz else None


def _moving_rms(t_s, samples, band_hz) -> np.ndarray:
    rate = 1.0 / float(np.median(np.diff(t_s)))
    high = sosfiltfilt(butterworth_sos(4, band_hz, rate, "high"), np.asarray(samples, dtype=float))
    width = max(1, int(round(RMS_WINDOW_S * rate)))
    return np.sqrt(np.convolve(high ** 2, np.ones(width) / width, mode="same"))


def high_band_floor(t_s, samples, band_hz: float) -> float:
    """A channel's floor in the cycle band: the median of its moving RMS there (the sensor's noise,
    wherever the record does not cycle for more than half its length).

    Parameters
    ----------
    t_s : ndarray
        Sample times, s (uniform).
    samples : ndarray
        The channel's samples.
    band_hz : float
        The band's start, Hz.
    """
    return float(np.median(_moving_rms(t_s, samples, band_hz)))


def merge_windows(windows, gap_s: float = 0.0) -> list:
    """Windows ``(start, end)`` sorted, with those overlapping or closer than ``gap_s`` joined.

    Parameters
    ----------
    windows : iterable of (float, float)
        Time windows, s.
    gap_s : float
        Join windows whose gap is below this, s.

    >>> merge_windows([(3, 4), (1, 2), (1.5, 2.5), (4.1, 5)], gap_s=0.2)
    [(1.0, 2.5), (3.0, 5.0)]
    """
    out = []
    for start, end in sorted((float(a), float(b)) for a, b in windows):
        if out and start <= out[-1][1] + gap_s:
            out[-1] = (out[-1][0], max(out[-1][1], end))
        else:
            out.append((start, end))
    return out


def cycle_windows(t_s, series: dict, band_hz: float, floors: dict = None) -> list:
    """The stretches where any channel limit-cycles: its moving RMS above ``band_hz`` at least
    :data:`CYCLE_RATIO` times its floor for at least :data:`MIN_CYCLE_S`.

    Parameters
    ----------
    t_s : ndarray
        Sample times, s (uniform).
    series : dict
        Channel -> samples at ``t_s``.
    band_hz : float
        The band's start (:func:`cycle_band_hz`), Hz.
    floors : dict, optional
        Channel -> its floor in the band (:func:`high_band_floor` of the measured channel); default each
        series' own. A simulation is judged against the measured floors (it has no noise).

    Returns
    -------
    list of (float, float)
        Windows ``(start, end)``, s, sorted and merged.
    """
    t_s = np.asarray(t_s, dtype=float)
    hot = np.zeros(t_s.size, dtype=bool)
    for channel, samples in series.items():
        rms = _moving_rms(t_s, samples, band_hz)
        floor = float(np.median(rms)) if floors is None else float(floors[channel])
        if floor > 0:
            hot |= rms > CYCLE_RATIO * floor
    edges = np.flatnonzero(np.diff(np.concatenate([[0], hot.astype(np.int8), [0]])))
    windows = [(float(t_s[a]), float(t_s[b - 1])) for a, b in zip(edges[::2], edges[1::2])]
    # A stretch is as long as the moving RMS's span more than what it holds (a strong burst lights every
    # window that overlaps it): a cycle must outlast that span by MIN_CYCLE_S.
    return [w for w in merge_windows(windows, RMS_WINDOW_S) if w[1] - w[0] - RMS_WINDOW_S >= MIN_CYCLE_S]


def _band_of(record, bandwidth_hz):
    """The cycle band of ``record``, or None (too slow, or not uniformly sampled)."""
    dt = np.diff(record.t_s)
    step = float(np.median(dt))
    if np.any(np.abs(dt - step) > 0.01 * step):
        return None
    return cycle_band_hz(bandwidth_hz, 1.0 / step)


def find_record_cycles(records, bandwidth_hz) -> list:
    """Set each record's :attr:`~hydrosize.calibrate.records.Record.cycles_s` to where it limit-cycles;
    return each record's floors (channel -> floor in the band; empty where it cannot be judged).

    Parameters
    ----------
    records : list of Record
        The fit's records (changed in place).
    bandwidth_hz : float or None
        The fit's band limit.
    """
    floors = []
    for record in records:
        band = _band_of(record, bandwidth_hz)
        if band is None:
            floors.append({})
            continue
        floor = {channel: high_band_floor(record.t_s, samples, band) for channel, samples in record.measured.items()}
        record.cycles_s = cycle_windows(record.t_s, record.measured, band, floor)
        floors.append(floor)
    return floors


def find_model_cycles(records, outputs, floors, bandwidth_hz) -> bool:
    """Add to each record's :attr:`~hydrosize.calibrate.records.Record.model_cycles_s` where its
    simulation limit-cycles outside the windows already left out; True if any window grew.

    Parameters
    ----------
    records : list of Record
        The fit's records (changed in place).
    outputs : list
        Per record, the simulated ``{channel: samples}`` at its times (a diverged simulation, a str, is
        skipped).
    floors : list of dict
        Per record, :func:`find_record_cycles`'s floors (the simulation has no noise of its own).
    bandwidth_hz : float or None
        The fit's band limit.
    """
    grew = False
    for record, output, floor in zip(records, outputs, floors):
        band = _band_of(record, bandwidth_hz)
        if band is None or not floor or isinstance(output, str):
            continue
        before = record.windows_s
        found = cycle_windows(record.t_s, {c: output[c] for c in floor}, band, floor)
        covered = [w for w in found if not any(a <= w[0] and w[1] <= b for a, b in before)]
        if covered:
            record.model_cycles_s = merge_windows([*record.model_cycles_s, *covered])
            grew = grew or record.windows_s != before
    return grew
