"""The identified family: every case's fitted transfer function (the discrete
set, a :class:`~hydrosize.lti.PlantFamily`) with the coefficient ranges in the
form of Tables 6.1/6.2 and the flagged cases.
"""
from __future__ import annotations

import numpy as np

from hydrosize.lti import PlantFamily

__all__ = ["EXCLUDING_FLAGS", "build_family"]

# Flags that keep a case out of the family whatever ``exclude_flagged`` says: its
# fit does not stand for the band the family is used over.
EXCLUDING_FLAGS = ("band not excited",)


def build_family(names, fits, flags, exclude_flagged=False, numerator_order=1, denominator_order=2) -> PlantFamily:
    """Collect the fitted cases into a family.

    Parameters
    ----------
    names : sequence of str
        Case names.
    fits : sequence of TransferFunctionFit or None
        Each case's fit (None where the experiment failed).
    flags : sequence of list of str
        Each case's flag reasons (empty: not flagged).
    exclude_flagged : bool
        Leave flagged cases out of the members. Cases without a usable fit,
        and those with a flag of :data:`EXCLUDING_FLAGS`, are always left out.
    numerator_order, denominator_order : int
        Orders, for the shape of an empty family.

    Returns
    -------
    PlantFamily
    """
    members, nums, dens, excluded = [], [], [], []
    flagged = {name: list(reasons) for name, reasons in zip(names, flags) if reasons}
    for name, fit, reasons in zip(names, fits, flags):
        usable = fit is not None and np.all(np.isfinite(fit.num)) and np.all(np.isfinite(fit.den))
        if not usable or (exclude_flagged and reasons) or any(r.startswith(EXCLUDING_FLAGS) for r in reasons):
            excluded.append(name)
            continue
        members.append(name)
        nums.append(fit.num)
        dens.append(fit.den)
    num = np.array(nums, dtype=float).reshape(len(members), numerator_order + 1)
    den = np.array(dens, dtype=float).reshape(len(members), denominator_order + 1)
    return PlantFamily(num=num, den=den, nominal_index=0, origin=np.array(["identified"] * len(members)),
                       case_names=members, flagged=flagged, excluded=excluded)
