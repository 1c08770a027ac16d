"""Quantitative feedback theory (QFT): robust velocity controllers for a plant family.

The pipeline of ``hydrosize qft-design`` as small, pure functions:
:mod:`~hydrosize.qft.family` (the uncertain plant set), :mod:`~hydrosize.qft.zpk`
(controllers and prefilters in the thesis's ``(s/z+1)`` form),
:mod:`~hydrosize.qft.requirements` (closed-loop specs),
:mod:`~hydrosize.qft.templates`, :mod:`~hydrosize.qft.bounds` (exact Nichols
bounds), :mod:`~hydrosize.qft.loopshaping` (automatic controller search),
:mod:`~hydrosize.qft.prefilter`, :mod:`~hydrosize.qft.analysis`,
:mod:`~hydrosize.qft.discretise`; :mod:`~hydrosize.qft.design` runs them from a
case spec's ``qft`` section.
"""
