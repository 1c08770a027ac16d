"""Sampled transfer functions: one discretiser, :func:`discretise`, giving a
:class:`DiscreteFilter` as second-order sections. Tustin is not prewarped
unless a frequency is given."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from hydrosize.lti.zpk import Zpk

__all__ = ["DiscreteFilter", "discretise"]


@dataclass
class DiscreteFilter:
    """A sampled transfer function.

    Attributes
    ----------
    num, den : ndarray
        Coefficients in z, highest power first (den[0] = 1).
    sos : ndarray, shape (sections, 6)
        Second-order sections (scipy's b0 b1 b2 a0 a1 a2 rows): what the
        sampled loop runs.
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

    @classmethod
    def from_sos(cls, sos, sample_time_s, method, prewarp_frequency_rad_s=None) -> "DiscreteFilter":
        """From stored second-order sections (num and den follow from them)."""
        sos = np.atleast_2d(np.asarray(sos, dtype=float))
        num, den = np.array([1.0]), np.array([1.0])
        for section in sos:  # scipy's sos2tf would warn on a delayed section's leading zero
            num, den = np.convolve(num, section[:3]), np.convolve(den, section[3:])
        return cls(num / den[0], den / den[0], sos, float(sample_time_s), str(method), prewarp_frequency_rad_s)

    def response(self, frequency_rad_s) -> np.ndarray:
        """Frequency response at z = exp(j w T_s).

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies, rad/s (below Nyquist).
        """
        z = np.exp(1j * np.asarray(frequency_rad_s, dtype=float) * self.sample_time_s)
        return np.polyval(self.num, z) / np.polyval(self.den, z)

    @property
    def nyquist_gain_db(self) -> float:
        """|C(z = -1)|, dB: the gain at the Nyquist frequency (``-inf`` where the
        filter has a zero there, as a Tustin-discretised strictly proper one)."""
        gain = abs(np.polyval(self.num, -1.0) / np.polyval(self.den, -1.0))
        return float(20 * np.log10(gain)) if gain > 0.0 else -math.inf

    def to_tf(self):
        """As a discrete-time ``control.TransferFunction``."""
        import control

        return control.tf(self.num, self.den, self.sample_time_s)


def discretise(system: Zpk, sample_time_s: float, method: str = "tustin",
               prewarp_frequency_rad_s: Optional[float] = None) -> DiscreteFilter:
    """Sample a continuous controller or prefilter.

    Works on the roots (not the polynomials), which keeps high-gain designs
    with decades between their corners well conditioned.

    Parameters
    ----------
    system : Zpk
    sample_time_s : float
        Sample time, s.
    method : {"tustin", "zoh"}
        Bilinear, or zero-order hold.
    prewarp_frequency_rad_s : float, optional
        Tustin only: the frequency where C(z) matches C(jw) exactly (below
        Nyquist). Default none: the plain bilinear map.

    Returns
    -------
    DiscreteFilter

    Examples
    --------
    >>> d = discretise(Zpk(1.0, poles_rad_s=(10.0,)), 1e-3)
    >>> round(float(abs(d.response([1e-3])[0])), 6)
    1.0
    """
    from scipy import signal

    zeros, poles, k = system.roots_and_gain()
    if prewarp_frequency_rad_s and prewarp_frequency_rad_s * sample_time_s >= math.pi:
        raise ValueError(f"prewarp frequency {prewarp_frequency_rad_s:g} rad/s is not below Nyquist "
                         f"({math.pi / sample_time_s:g} rad/s)")
    if method == "tustin":
        fs = 1.0 / sample_time_s
        if prewarp_frequency_rad_s:
            fs = prewarp_frequency_rad_s / (2.0 * np.tan(prewarp_frequency_rad_s * sample_time_s / 2.0))
        z, p, kd = signal.bilinear_zpk(zeros, poles, k, fs)
        sos = signal.zpk2sos(z, p, float(np.real(kd)))
        return DiscreteFilter.from_sos(sos, sample_time_s, method, prewarp_frequency_rad_s or None)
    if method != "zoh":
        raise ValueError(f"method {method!r}: tustin or zoh")
    z, p, kd, _ = signal.cont2discrete((zeros, poles, k), sample_time_s, method="zoh")
    z, p = np.atleast_1d(np.squeeze(z)), np.atleast_1d(np.squeeze(p))
    z = z[np.isfinite(z)]
    sos = signal.zpk2sos(z, p, float(np.real(kd)))
    # A strictly proper ZOH equivalent has fewer zeros than poles, and
    # zpk2sos fills the gap with zeros at z = 0, which advances it a sample
    # per missing zero: take each such zero back out (a one-sample shift of
    # a section's numerator).
    for _ in range(p.size - z.size):
        for section in sos:
            if section[2] == 0.0 and section[0] != 0.0:
                section[:3] = [0.0, section[0], section[1]]
                break
    return DiscreteFilter.from_sos(sos, sample_time_s, method, None)
