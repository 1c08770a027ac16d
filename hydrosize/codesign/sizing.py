"""The ``optimize`` stage's runner: valve sizing for either objective."""
from __future__ import annotations

from hydrosize.codesign.problem import ClosedLoopSizingProblem
from hydrosize.optimize import size_valves as size_for_problem
from hydrosize.optimize.problem import ValveSizingProblem
from hydrosize.specs import as_loaded_case

__all__ = ["size_valves"]


def size_valves(case, **options):
    """Size the valves for the case's ``optimize.objective``: the RMS jerk (chapter 5) or the
    closed loop (:class:`ClosedLoopSizingProblem`); every option as
    :func:`hydrosize.optimize.size_valves` takes it (a ``problem_type`` given replaces the
    objective's own, as the co-design's referenced sizing does).

    Returns
    -------
    ValveSizingResult
    """
    case = as_loaded_case(case)
    settings = case.section("optimize", "optimize", "docs/optimize.md")
    default = ClosedLoopSizingProblem if settings.objective == "closed_loop" else ValveSizingProblem
    problem_type = options.pop("problem_type", None) or default
    return size_for_problem(case, problem_type=problem_type, **options)
