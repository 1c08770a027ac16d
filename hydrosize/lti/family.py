"""A family of plants: the discrete set an identification fits, or the
uncertain set a QFT design works on (from coefficient intervals, a list of
transfer functions, or frequency-response data), with a nominal plant."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

__all__ = ["coefficient_labels", "coefficient_ranges", "pad_left", "PlantFamily", "polyval_rows"]


def coefficient_labels(numerator_order: int, denominator_order: int) -> list[str]:
    """Every coefficient, highest power first: ``b1, b0, a2, a1, a0`` for 1/2.

    Parameters
    ----------
    numerator_order, denominator_order : int
        The orders of the fitted transfer function.
    """
    return ([f"b{k}" for k in range(numerator_order, -1, -1)]
            + [f"a{k}" for k in range(denominator_order, -1, -1)])


def coefficient_ranges(num, den) -> dict:
    """``{name: (min, max)}`` over the rows of ``num`` and ``den``.

    Parameters
    ----------
    num, den : array_like, shape (n, k) or None
        Stacked coefficients, highest power first (None: no rational family, no ranges).
    """
    if num is None:
        return {}
    num, den = np.atleast_2d(num), np.atleast_2d(den)
    labels = coefficient_labels(num.shape[1] - 1, den.shape[1] - 1)
    values = np.hstack([num, den])
    if values.shape[0] == 0:
        return {label: (float("nan"), float("nan")) for label in labels}
    return {label: (float(values[:, k].min()), float(values[:, k].max())) for k, label in enumerate(labels)}


def pad_left(rows: Sequence[Sequence[float]]) -> np.ndarray:
    """Rows of different lengths as one array, each right-aligned (leading zeros: the same polynomial).

    Parameters
    ----------
    rows : sequence of sequence of float
        Polynomial coefficients, highest power first, one polynomial per row;
        at least one row.
    """
    width = max(len(r) for r in rows)
    out = np.zeros((len(rows), width))
    for i, r in enumerate(rows):
        out[i, width - len(r):] = r
    return out


def polyval_rows(coefficients: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Evaluate one polynomial per row (highest power first) at every ``s``.

    Parameters
    ----------
    coefficients : ndarray, shape (n, k)
        Polynomial coefficients, one polynomial per row.
    s : ndarray, shape (m,)
        Complex evaluation points.

    Returns
    -------
    ndarray, shape (n, m)
        Horner evaluation, vectorised over rows and points.
    """
    s = np.asarray(s, dtype=complex)
    out = np.zeros((coefficients.shape[0], s.size), dtype=complex)
    for j in range(coefficients.shape[1]):
        out = out * s[None, :] + coefficients[:, j:j + 1]
    return out


@dataclass
class PlantFamily:
    """A finite set of plants P_i(s), one of them the nominal.

    Attributes
    ----------
    num, den : ndarray, shape (n, k) or None
        Coefficients, highest power first, left-padded with zeros; ``None`` for
        a frequency-response-data family.
    nominal_index : int
        Which plant is the nominal P_0.
    origin : ndarray of str, shape (n,)
        How each plant was made: ``vertex``, ``edge``, ``interior``, ``nominal``,
        ``listed`` or ``frd``.
    frd_frequency_rad_s, frd_response : ndarray or None
        For a data family: the measured frequencies and complex responses (n, m).
    case_names : list of str
        The members' names, where they have any (an identified family: its cases).
    flagged : dict
        Case name -> reasons, for every flagged case of an identification (members or not).
    excluded : list of str
        Cases of an identification left out of the members.
    """

    num: Optional[np.ndarray]
    den: Optional[np.ndarray]
    nominal_index: int = 0
    origin: np.ndarray = field(default_factory=lambda: np.array([], dtype=str))
    frd_frequency_rad_s: Optional[np.ndarray] = None
    frd_response: Optional[np.ndarray] = None
    case_names: list = field(default_factory=list)
    flagged: dict = field(default_factory=dict)
    excluded: list = field(default_factory=list)

    @property
    def size(self) -> int:
        """Number of plants."""
        return (self.num if self.num is not None else self.frd_response).shape[0]

    @property
    def ranges(self) -> dict:
        """Coefficient name (``b1``, ``b0``, ``a2``, ``a1``, ``a0`` for 1/2) ->
        ``(min, max)`` over the members, as Tables 6.1/6.2 print them."""
        return coefficient_ranges(self.num, self.den)

    def transfer_functions(self) -> list:
        """The members as a list of :class:`control.TransferFunction`."""
        import control

        return [control.tf(n, d) for n, d in zip(self.num, self.den)]

    def _names(self, index) -> list:
        return [self.case_names[i] for i in index] if self.case_names else []

    @property
    def is_rational(self) -> bool:
        """True if every plant has a transfer function (poles can be checked)."""
        return self.num is not None

    def response(self, frequency_rad_s) -> np.ndarray:
        """Complex frequency response of every plant, shape (n, m).

        Parameters
        ----------
        frequency_rad_s : array_like
            Frequencies, rad/s. A data family is interpolated linearly in
            log-frequency on magnitude (dB) and unwrapped phase; outside its
            measured range it raises ``ValueError``.

        Returns
        -------
        ndarray, shape (n, m)
        """
        w = np.atleast_1d(np.asarray(frequency_rad_s, dtype=float))
        if self.is_rational:
            s = 1j * w
            return polyval_rows(self.num, s) / polyval_rows(self.den, s)
        grid = self.frd_frequency_rad_s
        if w.min() < grid.min() * (1 - 1e-9) or w.max() > grid.max() * (1 + 1e-9):
            raise ValueError(f"frequencies outside the measured range "
                             f"{grid.min():g}-{grid.max():g} rad/s of the data family")
        mag = 20 * np.log10(np.abs(self.frd_response))
        phase = np.unwrap(np.angle(self.frd_response), axis=1)
        x, xq = np.log10(grid), np.log10(w)
        out_mag = np.array([np.interp(xq, x, row) for row in mag])
        out_phase = np.array([np.interp(xq, x, row) for row in phase])
        return 10 ** (out_mag / 20) * np.exp(1j * out_phase)

    def take(self, index) -> "PlantFamily":
        """Only the plants at ``index`` (the first becomes the nominal).

        Parameters
        ----------
        index : int or array_like of int
            Rows of the family.
        """
        index = np.atleast_1d(np.asarray(index, dtype=int))
        pick = (lambda a: None if a is None else a[index])
        return PlantFamily(pick(self.num), pick(self.den), 0, self.origin[index],
                           self.frd_frequency_rad_s, pick(self.frd_response), self._names(index))

    def merged(self, other: "PlantFamily") -> "PlantFamily":
        """This family followed by the plants of ``other`` (same kind); nominal kept.

        Parameters
        ----------
        other : PlantFamily
            Rational if this one is, data if this one is.
        """
        if self.is_rational:
            width_n = max(self.num.shape[1], other.num.shape[1])
            width_d = max(self.den.shape[1], other.den.shape[1])
            pad = (lambda a, w: np.pad(a, ((0, 0), (w - a.shape[1], 0))))
            return PlantFamily(np.vstack([pad(self.num, width_n), pad(other.num, width_n)]),
                               np.vstack([pad(self.den, width_d), pad(other.den, width_d)]),
                               self.nominal_index, np.concatenate([self.origin, other.origin]))
        return PlantFamily(None, None, self.nominal_index, np.concatenate([self.origin, other.origin]),
                           self.frd_frequency_rad_s, np.vstack([self.frd_response, other.frd_response]))


