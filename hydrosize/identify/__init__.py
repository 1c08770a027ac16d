"""``identify``: frequency-domain identification (chapter 6). Chirp experiments
on the model or measured records, composite H1 frequency responses with
coherence, transfer-function fits, time-domain checks, and the plant family
handed to the QFT stage (:func:`identify`, :class:`IdentificationResult`,
artefact ``identify.h5``, :func:`read_family`).

>>> from hydrosize.identify.frf import estimate_frf, log_grid      # doctest: +SKIP
>>> frf = estimate_frf(t_s, u_v, v_m_s, log_grid(0.376, 18.85, 100))  # doctest: +SKIP
>>> from hydrosize.identify.fit import fit_transfer_function        # doctest: +SKIP
>>> fit = fit_transfer_function(frf)   # TF1: (b1 s + b0)/(s^2 + a1 s + a0)  # doctest: +SKIP
"""
from hydrosize.identify.artefact import read_family
from hydrosize.identify.result import CaseIdentification, IdentificationResult
from hydrosize.identify.run import case_flags, identify, identify_record, identify_records

__all__ = ["CaseIdentification", "IdentificationResult", "case_flags", "identify", "identify_record",
           "identify_records", "read_family"]
