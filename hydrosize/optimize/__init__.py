"""``optimize``: box-bounded global optimisation (MNM, PSO, CMA-ES) on any
function (:func:`minimize`), and valve sizing on a case (:func:`size_valves`),
its result (:class:`ValveSizingResult`), artefact (``optimize.h5``) and figures.

>>> from hydrosize.optimize import minimize
>>> minimize(lambda x: float((x ** 2).sum()), [(-1, 2), (-1, 2)]).fun < 1e-8
True
"""
from hydrosize.lazy import exports

# Imported when first used: importing the package loads none of them (numba, h5py).
__getattr__, __dir__, __all__ = exports(__name__, {
    "METHODS": ".core",
    "OptimizeResult": ".core",
    "RunRecord": ".core",
    "ValveSizingProblem": ".problem",
    "ValveSizingResult": ".result",
    "minimize": ".core",
    "resumable_run": ".run",
    "size_valves": ".run",
    "with_optimised_circuit": ".run",
    "with_upstream_circuit": ".run",
})
