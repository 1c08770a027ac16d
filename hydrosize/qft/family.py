"""Plant families from a list of transfer functions or frequency-response
data, with a selectable nominal plant (a family over a parameter box is
:class:`hydrosize.lti.UncertainPlant`)."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from hydrosize.lti.family import PlantFamily, pad_left

__all__ = ["family_from_frd", "family_from_list"]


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
