"""The floor of the package: linear time-invariant systems.

:class:`Zpk` (one transfer-function type, the thesis's two forms),
:func:`discretise` and :class:`DiscreteFilter` (one discretiser, second-order
sections), :class:`PlantFamily` (a set of plants, from identification or a
QFT spec), :class:`UncertainPlant` (plants over a parameter box). Imports numpy and scipy only (python-control lazily, for the
conversions); every other module may import it, it imports none of them.
"""
from hydrosize.lti.discrete import DiscreteFilter, discretise
from hydrosize.lti.family import PlantFamily, coefficient_labels, coefficient_ranges, polyval_rows
from hydrosize.lti.uncertain import ExpressionError, UncertainPlant
from hydrosize.lti.zpk import FORMS, UNITY, Zpk

__all__ = ["FORMS", "UNITY", "DiscreteFilter", "ExpressionError", "PlantFamily", "UncertainPlant", "Zpk", "coefficient_labels", "coefficient_ranges",
           "discretise", "polyval_rows"]
