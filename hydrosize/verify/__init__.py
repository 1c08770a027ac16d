"""``verify``: the nonlinear closed loop over loads x reference speeds x directions,
each point passed or failed against the T_L/T_U envelope (issue 18 item 3):
:func:`verify_design`, its result (:class:`VerificationResult`), artefact (``verify.h5``)
and figures."""
from hydrosize.lazy import exports

# Imported when first used: importing the package loads none of them (numba, h5py).
__getattr__, __dir__, __all__ = exports(__name__, {
    "VerificationResult": ".result",
    "verify_design": ".run",
})
