"""Co-design (issue 18): the valves sized for the closed loop.

:class:`ClosedLoopSizingProblem` scores a candidate circuit by the closed loop's
metrics over the case's ``closed_loop`` runs, its controller fixed: the problem of
``optimize.objective: closed_loop`` (:func:`hydrosize.optimize.size_valves`, the
``optimize`` stage's runner, names it). :func:`run_codesign` designs the valves and a controller per
direction together and runs the sequential thesis chain beside it, both on the
``verify`` grid (:class:`CodesignResult`, artefact ``codesign.h5``). It sits above :mod:`hydrosize.optimize` and
:mod:`hydrosize.closedloop`, which it composes.
"""
from hydrosize.lazy import exports

# Imported when first used: importing the package loads none of them (numba, h5py).
__getattr__, __dir__, __all__ = exports(__name__, {
    "ClosedLoopSizingProblem": ".problem",
    "CodesignResult": ".result",
    "closed_loop_score": ".problem",
    "run_codesign": ".run",
})
