"""The plant family: every case's fitted transfer function (the discrete set)
and the coefficient ranges in the form of Tables 6.1/6.2.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class PlantFamily:
    """A discrete set of fitted plants ``num/den`` (highest power first).

    Attributes
    ----------
    case_names : list of str
        The members, in case order.
    num : ndarray, shape (n_cases, numerator_order + 1)
    den : ndarray, shape (n_cases, denominator_order + 1)
        ``den[:, 0] == 1``.
    ranges : dict
        Coefficient name (``b1``, ``b0``, ``a2``, ``a1``, ``a0`` for TF1) ->
        ``(min, max)`` over the members, as Tables 6.1/6.2 print them.
    flagged : dict
        Case name -> reasons, for every flagged case (members or not).
    excluded : list of str
        Flagged cases left out of the members (``identify.exclude_flagged``).
    """

    case_names: list
    num: np.ndarray
    den: np.ndarray
    ranges: dict
    flagged: dict = field(default_factory=dict)
    excluded: list = field(default_factory=list)

    def transfer_functions(self) -> list:
        """The members as a list of :class:`control.TransferFunction` (m/s per V)."""
        import control

        return [control.tf(n, d) for n, d in zip(self.num, self.den)]


def coefficient_labels(numerator_order: int, denominator_order: int) -> list[str]:
    """Every coefficient, highest power first: ``b1, b0, a2, a1, a0`` for 1/2."""
    return ([f"b{k}" for k in range(numerator_order, -1, -1)]
            + [f"a{k}" for k in range(denominator_order, -1, -1)])


def coefficient_ranges(num: np.ndarray, den: np.ndarray) -> dict:
    """``{name: (min, max)}`` over the rows of ``num`` and ``den``."""
    num, den = np.atleast_2d(num), np.atleast_2d(den)
    labels = coefficient_labels(num.shape[1] - 1, den.shape[1] - 1)
    values = np.hstack([num, den])
    if values.shape[0] == 0:
        return {label: (float("nan"), float("nan")) for label in labels}
    return {label: (float(values[:, k].min()), float(values[:, k].max())) for k, label in enumerate(labels)}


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
        Leave flagged cases out of the members. Cases without a usable fit
        are always left out.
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
        if not usable or (exclude_flagged and reasons):
            excluded.append(name)
            continue
        members.append(name)
        nums.append(fit.num)
        dens.append(fit.den)
    num = np.array(nums, dtype=float).reshape(len(members), numerator_order + 1)
    den = np.array(dens, dtype=float).reshape(len(members), denominator_order + 1)
    return PlantFamily(case_names=members, num=num, den=den, ranges=coefficient_ranges(num, den),
                       flagged=flagged, excluded=excluded)
