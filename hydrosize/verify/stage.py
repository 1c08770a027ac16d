"""The ``verify`` stage's registry entry (collected by :mod:`hydrosize.stages`)."""
from hydrosize.entries import CIRCUIT_SECTIONS, Stage

__all__ = ["STAGE"]

STAGE = Stage(name="verify", section="verify", runner="hydrosize.verify:verify_design",
              result="hydrosize.verify:VerificationResult", artefact="verify.h5", kind="verification",
              inputs=("calibrate", "optimize", "qft-design"), reads=CIRCUIT_SECTIONS + ("closed_loop", "verify"),
              docs="docs/verify.md", title="Verification over the operating map",
              help="Run the closed loop over loads x reference speeds x directions and pass or fail each point "
                   "against the T_L/T_U envelope; exits 1 if any point fails.",
              own_inputs={"qft-design": ("closed_loop.controller", "closed_loop.prefilter", "closed_loop.qft_artefact")},
              order=7, preflight="hydrosize.preflight:loop_runs")
