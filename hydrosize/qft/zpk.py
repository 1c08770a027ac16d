"""Controllers and prefilters in the thesis's normalised form.

``G(s) = gain * prod(s/z + 1) * prod(s^2/wn^2 + 2 zeta s/wn + 1)
/ (s^integrators * prod(s/p + 1) * prod(s^2/wn^2 + 2 zeta s/wn + 1))``.
A positive real zero ``z`` is the left-half-plane root ``s = -z`` (eq. 6.18's
``(1/19 s + 1)``); ``gain`` is the low-frequency gain of ``s^integrators G``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Zpk:
    """A real rational transfer function in normalised factored form.

    Attributes
    ----------
    gain : float
        Gain of ``s^integrators G(s)`` at s -> 0.
    zeros_rad_s, poles_rad_s : tuple of float
        Real corner frequencies, rad/s (factor ``s/z + 1``; negative: right half-plane).
    complex_zeros, complex_poles : tuple of (wn_rad_s, zeta)
        Second-order factors ``s^2/wn^2 + 2 zeta s/wn + 1``.
    integrators : int
        Poles at the origin.
    """

    gain: float
    zeros_rad_s: tuple = ()
    poles_rad_s: tuple = ()
    complex_zeros: tuple = ()
    complex_poles: tuple = ()
    integrators: int = 0

    @classmethod
    def from_roots_form(cls, gain, zeros_rad_s=(), poles_rad_s=(), **kwargs) -> "Zpk":
        """Build from ``gain * prod(s + z) / prod(s + p)`` (eq. 6.19's form).

        Parameters
        ----------
        gain : float
            Leading coefficient of that form.
        zeros_rad_s, poles_rad_s : sequence of float
            Non-zero real roots ``s = -z``, ``s = -p``.
        **kwargs
            ``complex_zeros``, ``complex_poles`` and ``integrators`` as in :class:`Zpk`.

        Returns
        -------
        Zpk
        """
        normalised = float(gain) * np.prod(zeros_rad_s) / np.prod(poles_rad_s)
        return cls(normalised, tuple(map(float, zeros_rad_s)), tuple(map(float, poles_rad_s)), **kwargs)

    @property
    def relative_degree(self) -> int:
        """Poles minus zeros (integrators included)."""
        return (len(self.poles_rad_s) + 2 * len(self.complex_poles) + self.integrators
                - len(self.zeros_rad_s) - 2 * len(self.complex_zeros))

    @property
    def hf_gain(self) -> float:
        """|lim s^r G(s)| as s -> infinity, r the relative degree: the cost of feedback."""
        g = abs(self.gain)
        g *= np.prod(np.abs(self.poles_rad_s)) / np.prod(np.abs(self.zeros_rad_s))
        g *= np.prod([wn ** 2 for wn, _ in self.complex_poles]) / np.prod([wn ** 2 for wn, _ in self.complex_zeros])
        return float(g)

    @property
    def hf_gain_db(self) -> float:
        """:attr:`hf_gain` in dB."""
        return float(20 * np.log10(self.hf_gain))

    def num_den(self) -> tuple[np.ndarray, np.ndarray]:
        """Polynomial coefficients (highest power first) of numerator and denominator."""
        # np.convolve, not np.polymul: this runs inside the search loop.
        num = np.array([float(self.gain)])
        den = np.array([1.0])
        for z in self.zeros_rad_s:
            num = np.convolve(num, [1.0 / z, 1.0])
        for wn, zeta in self.complex_zeros:
            num = np.convolve(num, [1.0 / wn ** 2, 2 * zeta / wn, 1.0])
        for p in self.poles_rad_s:
            den = np.convolve(den, [1.0 / p, 1.0])
        for wn, zeta in self.complex_poles:
            den = np.convolve(den, [1.0 / wn ** 2, 2 * zeta / wn, 1.0])
        if self.integrators:
            den = np.concatenate([den, np.zeros(self.integrators)])
        return num, den

    def roots(self) -> tuple[np.ndarray, np.ndarray]:
        """Zeros and poles as complex roots in s, rad/s."""
        num, den = self.num_den()
        return np.roots(num), np.roots(den)

    def response(self, frequency_rad_s) -> np.ndarray:
        """Complex frequency response G(jw).

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies, rad/s.

        Returns
        -------
        ndarray of complex
        """
        s = 1j * np.asarray(frequency_rad_s, dtype=float)
        g = np.full(s.shape, complex(self.gain))
        for z in self.zeros_rad_s:
            g = g * (s / z + 1)
        for wn, zeta in self.complex_zeros:
            g = g * (s ** 2 / wn ** 2 + 2 * zeta * s / wn + 1)
        for p in self.poles_rad_s:
            g = g / (s / p + 1)
        for wn, zeta in self.complex_poles:
            g = g / (s ** 2 / wn ** 2 + 2 * zeta * s / wn + 1)
        return g / s ** self.integrators

    def to_tf(self):
        """The same transfer function as a ``control.TransferFunction``."""
        import control

        num, den = self.num_den()
        return control.tf(num, den)

    def describe(self) -> str:
        """One line in the thesis's notation."""
        parts = [f"{self.gain:.6g}"]
        parts += [f"(s/{z:.4g}+1)" for z in self.zeros_rad_s]
        parts += [f"(s^2/{wn:.4g}^2+2*{zeta:.3g}s/{wn:.4g}+1)" for wn, zeta in self.complex_zeros]
        den = ["s" * 1] * self.integrators + [f"(s/{p:.4g}+1)" for p in self.poles_rad_s]
        den += [f"(s^2/{wn:.4g}^2+2*{zeta:.3g}s/{wn:.4g}+1)" for wn, zeta in self.complex_poles]
        return "".join(parts) + (" / " + "".join(den) if den else "")
