"""``optimize``: box-bounded global optimisation (MNM, PSO, CMA-ES) on any
function (:func:`minimize`), and valve sizing on a case (:func:`size_valves`),
its result (:class:`ValveSizingResult`), artefact (``optimize.h5``) and figures.

>>> from hydrosize.optimize import minimize
>>> minimize(lambda x: float((x ** 2).sum()), [(-1, 2), (-1, 2)]).fun < 1e-8
True
"""
from hydrosize.optimize.core import METHODS, OptimizeResult, RunRecord, minimize
from hydrosize.optimize.problem import ValveSizingProblem
from hydrosize.optimize.result import ValveSizingResult
from hydrosize.optimize.run import resumable_run, size_valves, with_optimised_circuit, with_upstream_circuit

__all__ = ["METHODS", "OptimizeResult", "RunRecord", "ValveSizingProblem", "ValveSizingResult", "minimize",
           "resumable_run", "size_valves", "with_optimised_circuit", "with_upstream_circuit"]
