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
    """``(zeros, poles, k)`` of ``k Π(s - z)/Π(s - p)``: s-plane roots, rad/s,
    built from the factors (no polynomial is expanded)."""
    def pair(omega_n, zeta):
        root = -zeta * omega_n + 1j * omega_n * np.sqrt(complex(1.0 - zeta ** 2))
        return [root, np.conj(root)]
    zeros = [-float(z) for z in system.zeros_rad_s]
    poles = [-float(p) for p in system.poles_rad_s] + [0.0] * system.integrators
    for omega_n, zeta in system.complex_zeros:
        zeros += pair(omega_n, zeta)
    for omega_n, zeta in system.complex_poles:
        poles += pair(omega_n, zeta)
    # k(s/z + 1) = (k/z)(s + z); (s²/ω² + 2ζs/ω + 1) = (s² + 2ζωs + ω²)/ω²
    k = float(system.gain) / np.prod(system.zeros_rad_s) * np.prod(system.poles_rad_s)
    k *= np.prod([w ** 2 for w, _ in system.complex_poles]) / np.prod([w ** 2 for w, _ in system.complex_zeros])
    zeros, poles = np.array(zeros, dtype=complex), np.array(poles, dtype=complex)
    if np.all(zeros.imag == 0):
        zeros = zeros.real
    if np.all(poles.imag == 0):
        poles = poles.real
    return zeros, poles, float(k)


def discretise(system: Zpk, sample_s: float, method="tustin", prewarp_rad_s=None) -> np.ndarray:
    """Second-order sections of the discrete system, scipy's ``(n, 6)`` layout.

    Tustin works on the roots (not the polynomials), which keeps high-gain
    designs with decades between their corners well conditioned.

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
        return signal.zpk2sos(z, p, float(np.real(kd)))
    z, p, kd, _ = signal.cont2discrete((zeros, poles, k), sample_s, method="zoh")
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
    return sos
