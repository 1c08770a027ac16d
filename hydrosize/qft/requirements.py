"""Closed-loop requirements of a QFT design, as the library sees them.

Each closed-loop magnitude spec bounds one function of the loop L = G P over
its frequency range: robust stability |L/(1+L)| <= W, sensitivity and output
disturbance |1/(1+L)| <= W, input disturbance |P/(1+L)| <= W, control effort
|G/(1+L)| <= W; tracking keeps |F L/(1+L)| between |T_L| and |T_U|.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

__all__ = ["KINDS", "Requirement", "Tracking", "Weight", "numerator_of"]

#: Each closed-loop magnitude spec by the function of the loop it bounds, f = numerator / (1 + L)
#: with L = G P: ``L`` (T, robust stability), ``1`` (S: sensitivity, output disturbance), ``P``
#: (P S, input disturbance) or ``G`` (G S, control effort). The one table the bounds, the
#: analysis, the certification and the figures read; a new kind is a row here and its field in
#: the ``qft.specs`` section.
KINDS = {"robust_stability": "L", "sensitivity": "1", "output_disturbance": "1", "input_disturbance": "P",
         "effort": "G"}


def numerator_of(kind: str) -> str:
    """The numerator of the function a spec bounds (:data:`KINDS`); ``tracking`` bounds T, so ``L``.

    Parameters
    ----------
    kind : str
        A key of :data:`KINDS`, or ``tracking``.
    """
    return "L" if kind == "tracking" else KINDS[kind]


@dataclass(frozen=True)
class Weight:
    """A magnitude weight W(w): a constant, or |num(jw)/den(jw)|.

    Attributes
    ----------
    constant : float or None
        Linear magnitude used at every frequency.
    num, den : tuple of float
        Polynomial coefficients (highest power first) when ``constant`` is None.
    """

    constant: Optional[float] = None
    num: tuple = ()
    den: tuple = ()

    def magnitude(self, frequency_rad_s) -> np.ndarray:
        """Linear magnitude of the weight at each frequency (rad/s).

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies, rad/s.
        """
        w = np.asarray(frequency_rad_s, dtype=float)
        if self.constant is not None:
            return np.full(w.shape, float(self.constant))
        s = 1j * w
        return np.abs(np.polyval(self.num, s) / np.polyval(self.den, s))


@dataclass(frozen=True)
class Requirement:
    """One closed-loop magnitude spec over a frequency range.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    weight : Weight
        The bound W(w), linear.
    frequency_min_rad_s, frequency_max_rad_s : float
        Where it applies (0 and inf: every frequency).
    """

    kind: str
    weight: Weight
    frequency_min_rad_s: float = 0.0
    frequency_max_rad_s: float = np.inf

    def applies(self, frequency_rad_s) -> np.ndarray:
        """Boolean mask of the frequencies inside the range.

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies, rad/s.
        """
        w = np.asarray(frequency_rad_s, dtype=float)
        return (w >= self.frequency_min_rad_s * (1 - 1e-12)) & (w <= self.frequency_max_rad_s * (1 + 1e-12))

    @property
    def name(self) -> str:
        """The spec's name in tables and artefacts."""
        return self.kind


@dataclass(frozen=True)
class Tracking:
    """Tracking spec: T_L(w) <= |T(jw)| <= T_U(w) over a band.

    Attributes
    ----------
    lower_num, lower_den, upper_num, upper_den : tuple of float
        T_L and T_U, polynomial coefficients highest power first.
    frequency_min_rad_s, frequency_max_rad_s : float
        The tracking band.
    """

    lower_num: tuple
    lower_den: tuple
    upper_num: tuple
    upper_den: tuple
    frequency_min_rad_s: float
    frequency_max_rad_s: float

    name = "tracking"

    def lower(self, frequency_rad_s) -> np.ndarray:
        """|T_L(jw)|, linear.

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies, rad/s.
        """
        s = 1j * np.asarray(frequency_rad_s, dtype=float)
        return np.abs(np.polyval(self.lower_num, s) / np.polyval(self.lower_den, s))

    def upper(self, frequency_rad_s) -> np.ndarray:
        """|T_U(jw)|, linear.

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies, rad/s.
        """
        s = 1j * np.asarray(frequency_rad_s, dtype=float)
        return np.abs(np.polyval(self.upper_num, s) / np.polyval(self.upper_den, s))

    def spread_db(self, frequency_rad_s) -> np.ndarray:
        """delta(w) = 20 log10 |T_U|/|T_L|: the closed-loop spread the loop must achieve.

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies, rad/s.
        """
        return 20 * np.log10(self.upper(frequency_rad_s) / self.lower(frequency_rad_s))

    def applies(self, frequency_rad_s) -> np.ndarray:
        """Boolean mask of the frequencies inside the band.

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies, rad/s.
        """
        w = np.asarray(frequency_rad_s, dtype=float)
        return (w >= self.frequency_min_rad_s * (1 - 1e-12)) & (w <= self.frequency_max_rad_s * (1 + 1e-12))

    def step_bounds(self, time_s) -> tuple[np.ndarray, np.ndarray]:
        """Unit-step responses of T_L and T_U at ``time_s`` (the time-domain bounds).

        Parameters
        ----------
        time_s : array_like
            Evenly spaced times, s; the step is applied at the first.

        Returns
        -------
        low, high : ndarray
            The responses of T_L and T_U at ``time_s``.
        """
        from scipy import signal

        t = np.asarray(time_s, dtype=float)
        _, low = signal.step((self.lower_num, self.lower_den), T=t)
        _, high = signal.step((self.upper_num, self.upper_den), T=t)
        return low, high
