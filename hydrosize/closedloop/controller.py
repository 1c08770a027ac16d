"""Controllers and prefilters for the closed loop: from their spec forms to
the one transfer-function type of the package (:class:`hydrosize.qft.zpk.Zpk`)
and to discrete second-order sections.

The thesis writes its designs as ``k Π(s/z + 1) / Π(s/p + 1)`` (the
controllers, eqs. 6.18 and 6.70) and ``k Π(s + z) / Π(s + p)`` (the
prefilters, eqs. 6.19 and 6.71), with ``z`` and ``p`` positive numbers in
rad/s for the roots at ``s = -z`` and ``s = -p``.
"""
from __future__ import annotations

import numpy as np

from hydrosize.qft.zpk import Zpk

UNITY = Zpk(1.0)


def from_spec(gain, zeros_rad_s=(), poles_rad_s=(), integrators=0, form="time_constant",
              complex_zeros=(), complex_poles=()) -> Zpk:
    """The transfer function of a spec's gain, zeros and poles.

    Parameters
    ----------
    gain : float
        ``k``.
    zeros_rad_s, poles_rad_s : sequence of float
        Positive corner frequencies: roots at ``s = -z``, ``s = -p``.
    integrators : int
        Extra poles at the origin.
    form : {"time_constant", "zpk"}
        ``k Π(s/z + 1)/Π(s/p + 1)`` or ``k Π(s + z)/Π(s + p)``; complex
        pairs enter as ``s²/ω_n² + 2ζs/ω_n + 1`` or ``s² + 2ζω_n s + ω_n²``.
    complex_zeros, complex_poles : sequence of (omega_n, zeta)
        Second-order factors, rad/s and -.

    Returns
    -------
    Zpk
    """
    k = float(gain)
    if form == "zpk":
        # (s + z) = z (s/z + 1) and (s² + 2ζωs + ω²) = ω² (s²/ω² + 2ζs/ω + 1)
        k *= np.prod(zeros_rad_s) / np.prod(poles_rad_s)
        k *= np.prod([w ** 2 for w, _ in complex_zeros]) / np.prod([w ** 2 for w, _ in complex_poles])
    return Zpk(k, tuple(map(float, zeros_rad_s)), tuple(map(float, poles_rad_s)),
               tuple(map(tuple, complex_zeros)), tuple(map(tuple, complex_poles)), int(integrators))


def roots_and_gain(system: Zpk):
    """``(zeros, poles, k)`` of ``k Π(s - z)/Π(s - p)``: s-plane roots, rad/s."""
    num, den = system.num_den()
    return np.roots(num), np.roots(den), float(num[0] / den[0])


def discretise(system: Zpk, sample_s: float, method="tustin", prewarp_rad_s=None) -> np.ndarray:
    """Second-order sections of the discrete system, scipy's ``(n, 6)`` layout.

    Works on the roots (not the polynomials), which keeps high-gain designs
    with decades between their corners well conditioned.

    Parameters
    ----------
    system : Zpk
        The continuous system.
    sample_s : float
        Sample time, s.
    method : {"tustin", "zoh"}
        Bilinear (optionally prewarped), or zero-order hold.
    prewarp_rad_s : float, optional
        Tustin's match frequency, rad/s.

    Returns
    -------
    ndarray
    """
    from scipy import signal

    zeros, poles, k = roots_and_gain(system)
    if method == "tustin":
        fs = 1.0 / sample_s
        if prewarp_rad_s:
            fs = prewarp_rad_s / (2.0 * np.tan(prewarp_rad_s * sample_s / 2.0))
        z, p, kd = signal.bilinear_zpk(zeros, poles, k, fs)
    else:
        z, p, kd, _ = signal.cont2discrete((zeros, poles, k), sample_s, method="zoh")
        z, p = np.atleast_1d(np.squeeze(z)), np.atleast_1d(np.squeeze(p))
    return signal.zpk2sos(z, p, float(np.real(kd)))
