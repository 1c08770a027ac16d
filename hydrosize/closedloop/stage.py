"""The ``closed-loop`` stage's registry entry (collected by :mod:`hydrosize.stages`)."""
from hydrosize.entries import CIRCUIT_SECTIONS, Stage

__all__ = ["STAGE"]

STAGE = Stage(name="closed-loop", section="closed_loop", runner="hydrosize.closedloop:run_closed_loop",
              result="hydrosize.closedloop:ClosedLoopResult", artefact="closed_loop.h5", kind="closed_loop",
              inputs=("calibrate", "optimize", "qft-design"), reads=CIRCUIT_SECTIONS + ("closed_loop",),
              docs="docs/closed-loop.md",
              title="Closed loop",
              help="Run the sampled controller and prefilter on the nonlinear circuit: every reference step at every "
                   "load, with step-response metrics.",
              own_inputs={"qft-design": ("controller", "prefilter", "qft_artefact")},
              order=6, preflight="hydrosize.preflight:loop_runs")
