"""The uncertain plant family: from coefficient intervals, a list of transfer
functions, or frequency-response data, with a selectable nominal plant."""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np


def _pad_left(rows: Sequence[Sequence[float]]) -> np.ndarray:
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
    """

    num: Optional[np.ndarray]
    den: Optional[np.ndarray]
    nominal_index: int = 0
    origin: np.ndarray = field(default_factory=lambda: np.array([], dtype=str))
    frd_frequency_rad_s: Optional[np.ndarray] = None
    frd_response: Optional[np.ndarray] = None

    @property
    def size(self) -> int:
        """Number of plants."""
        return (self.num if self.num is not None else self.frd_response).shape[0]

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

    def subset(self, index) -> "PlantFamily":
        """The plants at ``index`` (the nominal is kept as plant 0 if it is dropped)."""
        index = np.asarray(index, dtype=int)
        if self.nominal_index not in index:
            index = np.concatenate([[self.nominal_index], index])
        nominal = int(np.flatnonzero(index == self.nominal_index)[0])
        pick = (lambda a: None if a is None else a[index])
        return PlantFamily(pick(self.num), pick(self.den), nominal, self.origin[index],
                           self.frd_frequency_rad_s, pick(self.frd_response))

    def take(self, index) -> "PlantFamily":
        """Only the plants at ``index`` (the first becomes the nominal)."""
        index = np.atleast_1d(np.asarray(index, dtype=int))
        pick = (lambda a: None if a is None else a[index])
        return PlantFamily(pick(self.num), pick(self.den), 0, self.origin[index],
                           self.frd_frequency_rad_s, pick(self.frd_response))

    def merged(self, other: "PlantFamily") -> "PlantFamily":
        """This family followed by the plants of ``other`` (same kind); nominal kept."""
        if self.is_rational:
            width_n = max(self.num.shape[1], other.num.shape[1])
            width_d = max(self.den.shape[1], other.den.shape[1])
            pad = (lambda a, w: np.pad(a, ((0, 0), (w - a.shape[1], 0))))
            return PlantFamily(np.vstack([pad(self.num, width_n), pad(other.num, width_n)]),
                               np.vstack([pad(self.den, width_d), pad(other.den, width_d)]),
                               self.nominal_index, np.concatenate([self.origin, other.origin]))
        return PlantFamily(None, None, self.nominal_index, np.concatenate([self.origin, other.origin]),
                           self.frd_frequency_rad_s, np.vstack([self.frd_response, other.frd_response]))


def family_from_list(num: Sequence[Sequence[float]], den: Sequence[Sequence[float]],
                     nominal_index: int = 0) -> PlantFamily:
    """A family from explicit transfer functions.

    Parameters
    ----------
    num, den : sequence of coefficient sequences
        One numerator and one denominator per plant, highest power first.
    nominal_index : int
        The nominal plant.

    Returns
    -------
    PlantFamily
    """
    if len(num) != len(den) or not num:
        raise ValueError("need the same, non-zero number of numerators and denominators")
    if not 0 <= nominal_index < len(num):
        raise ValueError(f"nominal index {nominal_index} outside 0..{len(num) - 1}")
    return PlantFamily(_pad_left(num), _pad_left(den), nominal_index,
                       np.array(["listed"] * len(num)))


def family_from_frd(frequency_rad_s, response, nominal_index: int = 0) -> PlantFamily:
    """A family from frequency-response data.

    Parameters
    ----------
    frequency_rad_s : array_like, shape (m,)
        Increasing frequencies, rad/s.
    response : array_like, shape (n, m)
        Complex response of each plant.
    nominal_index : int
        The nominal plant.

    Returns
    -------
    PlantFamily
    """
    w = np.asarray(frequency_rad_s, dtype=float)
    h = np.atleast_2d(np.asarray(response, dtype=complex))
    if h.shape[1] != w.size or np.any(np.diff(w) <= 0):
        raise ValueError("frequencies must increase and match the response columns")
    return PlantFamily(None, None, nominal_index, np.array(["frd"] * h.shape[0]), w, h)


@dataclass
class IntervalStructure:
    """A transfer-function structure with interval coefficients (Tables 6.1/6.2).

    Attributes
    ----------
    numerator, denominator : list of (low, high)
        Interval of each coefficient, highest power first; a fixed coefficient
        has low == high.
    """

    numerator: list
    denominator: list

    def _intervals(self):
        return [tuple(map(float, c)) for c in list(self.numerator) + list(self.denominator)]

    def coefficients(self, values) -> tuple[np.ndarray, np.ndarray]:
        """Split a vector of all coefficients into (num, den)."""
        n = len(self.numerator)
        return np.asarray(values[:n], dtype=float), np.asarray(values[n:], dtype=float)


def sample_intervals(structure: IntervalStructure, edge_points: int = 3, grid_points: int = 3,
                     nominal: Optional[Sequence[float]] = None) -> PlantFamily:
    """Sample an interval family: all vertices, points along every edge, an interior grid.

    Parameters
    ----------
    structure : IntervalStructure
        Coefficient intervals.
    edge_points : int
        Evenly spaced points strictly inside each edge of the parameter box.
    grid_points : int
        Points per uncertain coefficient of the strictly interior grid
        (``grid_points ** p`` plants for ``p`` uncertain coefficients).
    nominal : sequence of float, optional
        All coefficients of the nominal plant, highest power first (numerator
        then denominator); default the lower end of every interval. It is added
        as plant 0 unless it is already a sample.

    Returns
    -------
    PlantFamily
        Plants ordered: nominal, vertices, edges, interior.
    """
    intervals = structure._intervals()
    low = np.array([c[0] for c in intervals])
    high = np.array([c[1] for c in intervals])
    if np.any(high < low):
        raise ValueError("every interval needs low <= high")
    free = np.flatnonzero(high > low)
    p = free.size

    def point(unit):          # unit coordinates of the free coefficients -> all coefficients
        values = low.copy()
        values[free] = low[free] + np.asarray(unit) * (high[free] - low[free])
        return values

    rows, origin = [], []
    for corner in itertools.product([0.0, 1.0], repeat=p):
        rows.append(point(corner)), origin.append("vertex")
    inner = np.linspace(0, 1, edge_points + 2)[1:-1]
    for axis in range(p):
        others = [j for j in range(p) if j != axis]
        for corner in itertools.product([0.0, 1.0], repeat=p - 1):
            for t in inner:
                unit = np.zeros(p)
                unit[others] = corner
                unit[axis] = t
                rows.append(point(unit)), origin.append("edge")
    grid = np.linspace(0, 1, grid_points + 2)[1:-1]
    for unit in itertools.product(grid, repeat=p):
        rows.append(point(unit)), origin.append("interior")
    rows = np.array(rows).reshape(-1, low.size)
    nominal_values = low.copy() if nominal is None else np.asarray(nominal, dtype=float)
    if nominal_values.size != low.size:
        raise ValueError(f"nominal needs {low.size} coefficients, got {nominal_values.size}")
    match = np.flatnonzero(np.all(np.isclose(rows, nominal_values, rtol=1e-12, atol=0), axis=1))
    if match.size:
        rows = np.delete(rows, match[0], axis=0)
        origin_nominal = origin.pop(int(match[0]))
    else:
        origin_nominal = "nominal"
    rows = np.vstack([nominal_values, rows])
    origin = [origin_nominal] + origin
    n = len(structure.numerator)
    return PlantFamily(rows[:, :n].copy(), rows[:, n:].copy(), 0, np.array(origin))
