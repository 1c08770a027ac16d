"""Sampled implementation: C(z) and F(z) by Tustin (prewarped) or ZOH, as
second-order sections, and the analysis repeated on the sampled loop (the
plants discretised by ZOH, as a D/A converter holds the command)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from hydrosize.qft.analysis import TableRow, spec_margins
from hydrosize.qft.family import PlantFamily
from hydrosize.qft.requirements import Requirement, Tracking
from hydrosize.qft.zpk import Zpk


@dataclass
class DiscreteFilter:
    """A sampled transfer function.

    Attributes
    ----------
    num, den : ndarray
        Coefficients in z, highest power first (den[0] = 1).
    sos : ndarray, shape (sections, 6)
        Second-order sections (scipy's b0 b1 b2 a0 a1 a2 rows).
    sample_time_s : float
    method : str
    prewarp_frequency_rad_s : float or None
    """

    num: np.ndarray
    den: np.ndarray
    sos: np.ndarray
    sample_time_s: float
    method: str
    prewarp_frequency_rad_s: Optional[float]

    def response(self, frequency_rad_s) -> np.ndarray:
        """Frequency response at z = exp(j w T_s)."""
        z = np.exp(1j * np.asarray(frequency_rad_s, dtype=float) * self.sample_time_s)
        return np.polyval(self.num, z) / np.polyval(self.den, z)

    @property
    def nyquist_gain_db(self) -> float:
        """|C(z = -1)|, dB: the gain at the Nyquist frequency (``-inf`` where the
        controller has a zero there, as a Tustin-discretised strictly proper one)."""
        gain = abs(np.polyval(self.num, -1.0) / np.polyval(self.den, -1.0))
        return float(20 * np.log10(gain)) if gain > 0.0 else -math.inf

    def to_tf(self):
        """As a discrete-time ``control.TransferFunction``."""
        import control

        return control.tf(self.num, self.den, self.sample_time_s)


def discretise(zpk: Zpk, sample_time_s: float, method: str = "tustin",
               prewarp_frequency_rad_s: Optional[float] = None) -> DiscreteFilter:
    """Sample a continuous controller or prefilter.

    Parameters
    ----------
    zpk : Zpk
    sample_time_s : float
    method : {"tustin", "zoh"}
    prewarp_frequency_rad_s : float, optional
        Tustin only: the frequency where C(z) matches C(jw) exactly (below Nyquist).

    Returns
    -------
    DiscreteFilter
    """
    import control
    from scipy import signal

    sampled = control.sample_system(zpk.to_tf(), sample_time_s, method=method,
                                     prewarp_frequency=prewarp_frequency_rad_s if method == "tustin" else None)
    num = np.atleast_1d(np.squeeze(sampled.num[0][0]))
    den = np.atleast_1d(np.squeeze(sampled.den[0][0]))
    num, den = num / den[0], den / den[0]
    return DiscreteFilter(num, den, signal.tf2sos(num, den), sample_time_s, method,
                          prewarp_frequency_rad_s if method == "tustin" else None)


def _zoh_plants(family: PlantFamily, sample_time_s: float):
    """ZOH equivalents of every plant: one stacked matrix exponential, then back to num/den."""
    from scipy import linalg, signal

    systems = [signal.tf2ss(np.trim_zeros(num, "f"), den) for num, den in zip(family.num, family.den)]
    order = max(a.shape[0] for a, *_ in systems)
    aug = np.zeros((len(systems), order + 1, order + 1))
    for i, (a, b, _, _) in enumerate(systems):
        k = a.shape[0]
        aug[i, :k, :k], aug[i, :k, order] = a * sample_time_s, b[:, 0] * sample_time_s
    e = linalg.expm(aug)
    out = []
    for i, (a, b, c, d) in enumerate(systems):
        k = a.shape[0]
        numd, dend = signal.ss2tf(e[i, :k, :k], e[i, :k, order:order + 1], c, d)
        out.append((np.atleast_1d(np.squeeze(numd)), np.atleast_1d(dend)))
    return out


@dataclass
class SampledAnalysis:
    """The analysis on the sampled loop.

    Attributes
    ----------
    rows : list of TableRow
    margins : list of SpecMargin
    frequency_rad_s : ndarray
        The analysis grid below Nyquist.
    max_pole_magnitude : ndarray, shape (n,)
        Largest |z| of each plant's closed loop.
    broken : list of str
        Specs met by the continuous design but not by the sampled one.
    """

    rows: list
    margins: list
    frequency_rad_s: np.ndarray
    max_pole_magnitude: np.ndarray
    broken: list

    @property
    def all_specs_met(self) -> bool:
        """Every row met."""
        return all(r.met for r in self.rows)


def analyse_sampled(controller: DiscreteFilter, prefilter: DiscreteFilter, family: PlantFamily,
                    requirements: Sequence[Requirement], tracking: Optional[Tracking], frequency_rad_s,
                    continuous_rows: Sequence[TableRow] = ()) -> SampledAnalysis:
    """Repeat the stability and frequency checks with C(z), F(z) and ZOH plants.

    Parameters
    ----------
    controller, prefilter : DiscreteFilter
    family : PlantFamily
        Rational plants.
    requirements : sequence of Requirement
    tracking : Tracking, optional
    frequency_rad_s : ndarray
        Dense grid; only frequencies below Nyquist are used.
    continuous_rows : sequence of TableRow
        The continuous analysis, to name what sampling breaks.

    Returns
    -------
    SampledAnalysis
    """
    ts = controller.sample_time_s
    w = np.asarray(frequency_rad_s, dtype=float)
    w = w[w < np.pi / ts * (1 - 1e-9)]
    z = np.exp(1j * w * ts)
    plants = _zoh_plants(family, ts)
    P = np.array([np.polyval(n, z) / np.polyval(d, z) for n, d in plants])
    margins = spec_margins(w, P, controller.response(w), requirements, tracking, prefilter.response(w))
    radius = np.zeros(len(plants))
    for i, (n, d) in enumerate(plants):
        char = np.polyadd(np.polymul(controller.den, d), np.polymul(controller.num, n))
        radius[i] = np.abs(np.roots(np.trim_zeros(char, "f"))).max()
    worst = int(np.argmax(radius))
    # Expressed like the continuous row: -ln|z|/T_s is the decay rate, 1/s.
    rows = [TableRow("closed_loop_stability", True, bool(np.all(radius < 1)),
                     float(-np.log(radius[worst]) / ts), "1/s", worst_plant=worst)]
    for m in margins:
        value, where, plant = m.worst
        rows.append(TableRow(m.name, True, bool(value >= 0), value, "dB", where, worst_plant=plant))
    met_before = {r.spec for r in continuous_rows if r.met}
    broken = [r.spec for r in rows if not r.met and r.spec in met_before]
    return SampledAnalysis(rows, margins, w, radius, broken)
