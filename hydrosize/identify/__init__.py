"""``identify``: frequency-domain identification (chapter 6). Chirp experiments
on the model or measured records, composite H1 frequency responses with
coherence, transfer-function fits, time-domain checks, and the plant family
handed to the QFT stage (:func:`identify_plants`, :class:`IdentificationResult`,
artefact ``identify.h5``, :func:`read_family`).

Any record: here 0.2/(s + 2) driven by white noise, sampled at 100 Hz.

>>> import numpy as np
>>> from scipy import signal
>>> from hydrosize.identify.frf import estimate_frf, log_grid
>>> from hydrosize.identify.fit import fit_transfer_function
>>> t_s = np.arange(0, 200, 0.01)
>>> u_v = np.random.default_rng(0).standard_normal(t_s.size)
>>> _, v_m_s, _ = signal.lsim(([0.2], [1, 2]), u_v, t_s)
>>> frf = estimate_frf(t_s, u_v, v_m_s, log_grid(0.3, 10, 60))
>>> fit = fit_transfer_function(frf, numerator_order=0, denominator_order=1, band_rad_s=(0.3, 10))
>>> np.round(fit.den / fit.den[0], 1), np.round(fit.num / fit.den[0], 2)
(array([1., 2.]), array([0.2]))
"""
from hydrosize.lazy import exports

# Imported when first used: importing the package loads none of them (numba, h5py).
__getattr__, __dir__, __all__ = exports(__name__, {
    "CaseIdentification": ".result",
    "IdentificationResult": ".result",
    "case_flags": ".run",
    "identify_plants": ".run",
    "identify_record": ".run",
    "identify_records": ".run",
    "read_family": ".artefact",
})
