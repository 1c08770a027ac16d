"""``qft-design``: robust velocity controllers for a plant family by
quantitative feedback theory (QFT): :func:`design_qft` runs a case's ``qft``
section, :class:`QftResult` is what it found (artefact ``qft.h5``, figures
6.14-6.20).

The steps, as small pure functions: :mod:`~hydrosize.qft.family` (the
uncertain plant set), :mod:`~hydrosize.qft.requirements` (closed-loop specs),
:mod:`~hydrosize.qft.templates`, :mod:`~hydrosize.qft.bounds` (exact Nichols
bounds), :mod:`~hydrosize.qft.loopshaping` (automatic controller search),
:mod:`~hydrosize.qft.prefilter`, :mod:`~hydrosize.qft.analysis`,
:mod:`~hydrosize.qft.discretise` (the sampled loop); :mod:`~hydrosize.qft.design`
composes them from the spec. Transfer functions are :class:`hydrosize.lti.Zpk`.
"""
from hydrosize.lazy import exports

# Imported when first used: importing the package loads none of them (numba, h5py).
__getattr__, __dir__, __all__ = exports(__name__, {
    "QftResult": ".result",
    "SearchSummary": ".result",
    "design_qft": ".run",
})
