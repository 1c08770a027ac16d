"""The uncertain plant family: from coefficient intervals, a list of transfer
functions, or frequency-response data, with a selectable nominal plant."""
from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from hydrosize.lti.family import PlantFamily, pad_left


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
    return PlantFamily(pad_left(num), pad_left(den), nominal_index,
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
