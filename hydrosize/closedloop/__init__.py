"""``closed-loop``: the designed controller and prefilter, sampled, on the
nonlinear circuit (sections 6.3, 6.6): :func:`run_closed_loop`, its result
(:class:`ClosedLoopResult`), artefact (``closed_loop.h5``) and figure."""
from hydrosize.closedloop.result import ClosedLoopResult, ClosedLoopRun, SampledController
from hydrosize.closedloop.run import run_closed_loop, sampled_controller

__all__ = ["ClosedLoopResult", "ClosedLoopRun", "SampledController", "run_closed_loop", "sampled_controller"]
