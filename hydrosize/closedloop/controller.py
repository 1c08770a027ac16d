"""Controllers and prefilters: from their spec forms to continuous transfer
functions and to discrete second-order sections.

The thesis writes its designs as ``k Π(s/z + 1) / Π(s/p + 1)`` (the
controllers, eqs. 6.18 and 6.70) and ``k Π(s + z) / Π(s + p)`` (the
prefilters, eqs. 6.19 and 6.71), with ``z`` and ``p`` positive numbers in
rad/s for the roots at ``s = -z`` and ``s = -p``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ContinuousZpk:
    """Zeros, poles (rad/s, as roots in the s-plane) and gain of ``k Π(s - z)/Π(s - p)``."""

    zeros: np.ndarray
    poles: np.ndarray
    gain: float

    def response(self, omega_rad_s) -> np.ndarray:
        """Frequency response at ``omega_rad_s``."""
        s = 1j * np.asarray(omega_rad_s, dtype=float)
        value = np.full(s.shape, self.gain, dtype=complex)
        for z in self.zeros:
            value *= s - z
        for p in self.poles:
            value /= s - p
        return value

    def to_control(self):
        """As a ``control.TransferFunction``."""
        import control
        num = np.real_if_close(self.gain * np.poly(self.zeros)) if self.zeros.size else np.array([self.gain])
        den = np.real_if_close(np.poly(self.poles)) if self.poles.size else np.array([1.0])
        return control.tf(np.real(num), np.real(den))


def _pair(omega_n, zeta):
    root = complex(-zeta * omega_n, omega_n * np.sqrt(complex(1.0 - zeta ** 2)).real)
    if zeta >= 1.0:  # two real roots
        d = omega_n * np.sqrt(zeta ** 2 - 1.0)
        return [-zeta * omega_n + d, -zeta * omega_n - d]
    return [root, root.conjugate()]


def from_spec(gain, zeros_rad_s=(), poles_rad_s=(), integrators=0, form="time_constant",
              complex_zeros=(), complex_poles=()) -> ContinuousZpk:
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
    ContinuousZpk
    """
    zeros = [-float(z) for z in zeros_rad_s]
    poles = [-float(p) for p in poles_rad_s] + [0.0] * int(integrators)
    k = float(gain)
    if form == "time_constant":
        # (s/z + 1) = (s + z)/z and (s²/ω² + 2ζs/ω + 1) = (s² + 2ζωs + ω²)/ω²
        k *= np.prod([1.0 / float(z) for z in zeros_rad_s]) / np.prod([1.0 / float(p) for p in poles_rad_s])
        k *= np.prod([1.0 / w ** 2 for w, _ in complex_zeros]) / np.prod([1.0 / w ** 2 for w, _ in complex_poles])
    for omega_n, zeta in complex_zeros:
        zeros += _pair(omega_n, zeta)
    for omega_n, zeta in complex_poles:
        poles += _pair(omega_n, zeta)
    return ContinuousZpk(np.array(zeros, dtype=complex if any(isinstance(z, complex) for z in zeros) else float),
                         np.array(poles, dtype=complex if any(isinstance(p, complex) for p in poles) else float), k)


def discretise(system: ContinuousZpk, sample_s: float, method="tustin", prewarp_rad_s=None) -> np.ndarray:
    """Second-order sections of the discrete system, scipy's ``(n, 6)`` layout.

    Parameters
    ----------
    system : ContinuousZpk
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

    if method == "tustin":
        fs = 1.0 / sample_s
        if prewarp_rad_s:
            fs = prewarp_rad_s / (2.0 * np.tan(prewarp_rad_s * sample_s / 2.0))
        z, p, k = signal.bilinear_zpk(system.zeros, system.poles, system.gain, fs)
    else:
        z, p, k, _ = signal.cont2discrete((system.zeros, system.poles, system.gain), sample_s, method="zoh")
        z, p = np.atleast_1d(np.squeeze(z)), np.atleast_1d(np.squeeze(p))
    return signal.zpk2sos(z, p, float(np.real(k)))
