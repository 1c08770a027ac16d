"""``verify``: the nonlinear closed loop over loads x reference speeds x directions,
each point passed or failed against the T_L/T_U envelope (issue 18 item 3):
:func:`verify`, its result (:class:`VerificationResult`), artefact (``verify.h5``)
and figures."""
from hydrosize.verify.result import VerificationResult
from hydrosize.verify.run import verify

__all__ = ["VerificationResult", "verify"]
