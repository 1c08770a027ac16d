"""Linear time-invariant systems: the one transfer-function type of the package.

Every stage's transfer functions (controllers, prefilters, tracking bounds,
weights) are :class:`Zpk`, in the thesis's normalised factored form

``G(s) = gain * prod(s/z + 1) * prod(s^2/wn^2 + 2 zeta s/wn + 1)
/ (s^integrators * prod(s/p + 1) * prod(s^2/wn^2 + 2 zeta s/wn + 1))``.

A positive real zero ``z`` is the left-half-plane root ``s = -z`` (eq. 6.18's
``(1/19 s + 1)``); ``gain`` is the low-frequency gain of ``s^integrators G``.
Two spec forms lead here (:meth:`Zpk.from_form`): ``time_constant``, the form
above, and ``roots``, ``k prod(s + z) / prod(s + p)`` (eq. 6.19's prefilter).

"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FORMS", "UNITY", "Zpk"]

FORMS = ("time_constant", "roots")


def _pair_roots(omega_n: float, zeta: float) -> list:
    """The two roots of ``s^2 + 2 zeta wn s + wn^2``: a conjugate pair, or two real roots (|zeta| >= 1)."""
    if abs(zeta) >= 1.0:
        spread = omega_n * np.sqrt(zeta ** 2 - 1.0)
        return [-zeta * omega_n + spread, -zeta * omega_n - spread]
    root = -zeta * omega_n + 1j * omega_n * np.sqrt(1.0 - zeta ** 2)
    return [root, np.conj(root)]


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

    # ------------------------------------------------------------ construction
    @classmethod
    def from_form(cls, gain, zeros_rad_s=(), poles_rad_s=(), complex_zeros=(), complex_poles=(),
                  integrators=0, form="time_constant") -> "Zpk":
        """Build from a spec's gain, zeros and poles in either thesis form.

        Parameters
        ----------
        gain : float
            ``k`` of the chosen form.
        zeros_rad_s, poles_rad_s : sequence of float
            Non-zero real corners, rad/s: roots at ``s = -z``, ``s = -p``.
        complex_zeros, complex_poles : sequence of (wn_rad_s, zeta)
            Second-order factors.
        integrators : int
            Poles at the origin.
        form : {"time_constant", "roots"}
            ``k prod(s/z+1)/prod(s/p+1)`` (eq. 6.18) or ``k prod(s+z)/prod(s+p)``
            (eq. 6.19); complex pairs enter as ``s^2/wn^2 + 2 zeta s/wn + 1`` or
            ``s^2 + 2 zeta wn s + wn^2``.

        Returns
        -------
        Zpk

        Examples
        --------
        >>> Zpk.from_form(2.0, [4.0], [8.0], form="roots").gain    # 2 (s+4)/(s+8) = 1 (s/4+1)/(s/8+1)
        1.0
        """
        if form not in FORMS:
            raise ValueError(f"form {form!r}: one of {', '.join(FORMS)}")
        k = float(gain)
        complex_zeros = tuple((float(w), float(z)) for w, z in complex_zeros)
        complex_poles = tuple((float(w), float(z)) for w, z in complex_poles)
        if form == "roots":
            # (s + z) = z (s/z + 1) and (s^2 + 2 zeta wn s + wn^2) = wn^2 (s^2/wn^2 + 2 zeta s/wn + 1)
            k *= float(np.prod(zeros_rad_s)) / float(np.prod(poles_rad_s))
            k *= (float(np.prod([w ** 2 for w, _ in complex_zeros]))
                  / float(np.prod([w ** 2 for w, _ in complex_poles])))
        return cls(k, tuple(map(float, zeros_rad_s)), tuple(map(float, poles_rad_s)), complex_zeros,
                   complex_poles, int(integrators))

    @classmethod
    def from_polynomials(cls, num, den) -> "Zpk":
        """Factor ``num(s)/den(s)`` (highest power first) into the normalised form.

        Roots at the origin of the denominator become integrators; a zero at
        the origin has no place in the form and raises ``ValueError``.

        Examples
        --------
        >>> Zpk.from_polynomials([1.0], [0.5, 1.0]).poles_rad_s
        (2.0,)
        """
        num = np.trim_zeros(np.asarray(num, dtype=float), "f")
        den = np.trim_zeros(np.asarray(den, dtype=float), "f")
        if num.size == 0 or den.size == 0:
            raise ValueError("numerator and denominator must not be all zero")
        integrators = 0
        while den.size > 1 and den[-1] == 0.0:
            den, integrators = den[:-1], integrators + 1
        if num.size > 1 and num[-1] == 0.0:
            raise ValueError("a zero at the origin (s = 0) cannot be written in the normalised form")

        def factors(coefficients):
            real, pairs = [], []
            for r in np.roots(coefficients):
                if abs(r.imag) <= 1e-9 * max(1.0, abs(r)):
                    real.append(-float(r.real))
                elif r.imag > 0:
                    wn = float(abs(r))
                    pairs.append((wn, float(-r.real / wn)))
            return tuple(real), tuple(pairs)

        zeros, complex_zeros = factors(num)
        poles, complex_poles = factors(den)
        # Low-frequency gain of s^i G(s): the ratio of the lowest coefficients.
        return cls(float(num[-1] / den[-1]), zeros, poles, complex_zeros, complex_poles, integrators)

    @classmethod
    def from_tf(cls, system) -> "Zpk":
        """From a continuous SISO ``control.TransferFunction``."""
        return cls.from_polynomials(np.squeeze(system.num[0][0]), np.squeeze(system.den[0][0]))

    # ------------------------------------------------------------ properties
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

    # ------------------------------------------------------------ conversions
    def num_den(self) -> tuple[np.ndarray, np.ndarray]:
        """Polynomial coefficients (highest power first) of numerator and denominator."""
        # np.convolve, not np.polymul: this runs inside the QFT search loop.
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

    def roots_and_gain(self) -> tuple[np.ndarray, np.ndarray, float]:
        """``(zeros, poles, k)`` of ``k prod(s - z)/prod(s - p)``: s-plane roots, rad/s,
        built from the factors (no polynomial is expanded, so high-gain designs
        with decades between their corners stay well conditioned)."""
        zeros = [-float(z) for z in self.zeros_rad_s]
        poles = [-float(p) for p in self.poles_rad_s] + [0.0] * self.integrators
        for omega_n, zeta in self.complex_zeros:
            zeros += _pair_roots(omega_n, zeta)
        for omega_n, zeta in self.complex_poles:
            poles += _pair_roots(omega_n, zeta)
        # k(s/z + 1) = (k/z)(s + z); (s^2/wn^2 + 2 zeta s/wn + 1) = (s^2 + 2 zeta wn s + wn^2)/wn^2
        k = float(self.gain) / np.prod(self.zeros_rad_s) * np.prod(self.poles_rad_s)
        k *= np.prod([w ** 2 for w, _ in self.complex_poles]) / np.prod([w ** 2 for w, _ in self.complex_zeros])
        zeros, poles = np.array(zeros, dtype=complex), np.array(poles, dtype=complex)
        if np.all(zeros.imag == 0):
            zeros = zeros.real
        if np.all(poles.imag == 0):
            poles = poles.real
        return zeros, poles, float(k)

    def roots(self) -> tuple[np.ndarray, np.ndarray]:
        """Zeros and poles as complex roots in s, rad/s."""
        zeros, poles, _ = self.roots_and_gain()
        return np.asarray(zeros, dtype=complex), np.asarray(poles, dtype=complex)

    def to_tf(self):
        """The same transfer function as a ``control.TransferFunction``."""
        import control

        num, den = self.num_den()
        return control.tf(num, den)

    def to_sos(self) -> np.ndarray:
        """Continuous second-order sections, scipy's ``(n, 6)`` layout in s."""
        from scipy import signal

        zeros, poles, k = self.roots_and_gain()
        return signal.zpk2sos(zeros, poles, k, analog=True)

    # ------------------------------------------------------------ evaluation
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

    def step(self, time_s) -> np.ndarray:
        """Unit-step response, computed from the roots.

        Parameters
        ----------
        time_s : array_like
            Times from 0, s, evenly spaced.
        """
        from scipy import signal

        _, response = signal.step(signal.ZerosPolesGain(*self.roots_and_gain()), T=np.asarray(time_s, float))
        return response

    def describe(self) -> str:
        """One line in the thesis's notation."""
        parts = [f"{self.gain:.6g}"]
        parts += [f"(s/{z:.4g}+1)" for z in self.zeros_rad_s]
        parts += [f"(s^2/{wn:.4g}^2+2*{zeta:.3g}s/{wn:.4g}+1)" for wn, zeta in self.complex_zeros]
        den = ["s"] * self.integrators + [f"(s/{p:.4g}+1)" for p in self.poles_rad_s]
        den += [f"(s^2/{wn:.4g}^2+2*{zeta:.3g}s/{wn:.4g}+1)" for wn, zeta in self.complex_poles]
        return "".join(parts) + (" / " + "".join(den) if den else "")


UNITY = Zpk(1.0)
