"""Plant templates: the family's responses at the design frequencies."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hydrosize.lti import PlantFamily

__all__ = ["compute_template", "default_design_frequencies", "Template"]


@dataclass
class Template:
    """The family's frequency responses at the design frequencies.

    Attributes
    ----------
    frequency_rad_s : ndarray, shape (K,)
    response : ndarray of complex, shape (K, n)
        P_i(jw_k).
    nominal_index : int
        Column of the nominal plant.
    origin : ndarray of str, shape (n,)
        How each plant was made (the family's ``origin``: vertex, edge, ...).
    """

    frequency_rad_s: np.ndarray
    response: np.ndarray
    nominal_index: int
    origin: np.ndarray = field(default_factory=lambda: np.array([], dtype=str))

    @property
    def nominal(self) -> np.ndarray:
        """P_0(jw_k), shape (K,)."""
        return self.response[:, self.nominal_index]

    @property
    def magnitude_db(self) -> np.ndarray:
        """20 log10 |P_i(jw_k)|, shape (K, n)."""
        return 20 * np.log10(np.abs(self.response))

    @property
    def phase_deg(self) -> np.ndarray:
        """Phase of each plant in degrees: the nominal's in (-360, 0] as on a
        Nichols chart, every other plant within 180 degrees of it (so a template
        is drawn in one piece)."""
        nominal = np.degrees(np.angle(self.nominal))
        nominal = np.where(nominal > 0, nominal - 360, nominal)
        return nominal[:, None] + np.degrees(np.angle(self.ratio()))

    def ratio(self) -> np.ndarray:
        """P_i/P_0 at each frequency, shape (K, n): the template relative to the nominal."""
        return self.response / self.nominal[:, None]


def compute_template(family: PlantFamily, frequency_rad_s) -> Template:
    """Templates of a family at the given frequencies.

    Parameters
    ----------
    family : PlantFamily
        The plants.
    frequency_rad_s : array_like
        Design frequencies, rad/s.

    Returns
    -------
    Template
    """
    w = np.atleast_1d(np.asarray(frequency_rad_s, dtype=float))
    return Template(w, family.response(w).T.copy(), family.nominal_index, family.origin)


def default_design_frequencies(band_rad_s, count: int = 8) -> np.ndarray:
    """``count`` log-spaced frequencies spanning the band (ends included), rad/s.

    Parameters
    ----------
    band_rad_s : (float, float)
        The band's lower and upper frequency, rad/s.
    count : int
        Number of frequencies.
    """
    low, high = band_rad_s
    return np.geomspace(low, high, count)
