"""Box-bounded global optimisation (MNM, PSO) and the valve-sizing problem.

>>> from hydrosize.optimize import minimize
>>> minimize(lambda x: float((x ** 2).sum()), [(-1, 2), (-1, 2)]).fun < 1e-8
True
"""
from hydrosize.optimize.core import METHODS, OptimizeResult, RunRecord, minimize

__all__ = ["METHODS", "OptimizeResult", "RunRecord", "minimize"]
