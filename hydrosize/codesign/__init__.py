"""Co-design (issue 18): the valves sized for the closed loop.

:class:`ClosedLoopSizingProblem` scores a candidate circuit by the closed loop's
metrics over the case's ``closed_loop`` runs, its controller fixed;
:func:`size_valves` is the ``optimize`` stage's runner for either objective
(``optimize.objective``). It sits above :mod:`hydrosize.optimize` and
:mod:`hydrosize.closedloop`, which it composes.
"""
from hydrosize.codesign.problem import ClosedLoopSizingProblem, closed_loop_score
from hydrosize.codesign.run import size_valves

__all__ = ["ClosedLoopSizingProblem", "closed_loop_score", "size_valves"]
