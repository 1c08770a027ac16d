"""The ``optimize`` stage's registry entry (collected by :mod:`hydrosize.stages`)."""
from hydrosize.entries import CIRCUIT_SECTIONS, Stage

__all__ = ["STAGE"]

STAGE = Stage(name="optimize", section="optimize", runner="hydrosize.optimize:size_valves",
              result="hydrosize.optimize:ValveSizingResult", artefact="optimize.h5", kind="optimization",
              inputs=("calibrate",),
              reads=CIRCUIT_SECTIONS + ("signal", "optimize"), reads_when={"closed_loop": ("optimize.objective", "closed_loop")},
              docs="docs/optimize.md", title="Valve sizing (optimize)",
              help="Size the valves: minimise RMS jerk (or, objective: closed_loop, the closed loop's metrics) over free "
                   "circuit parameters by MNM, PSO or CMA-ES; writes "
                   "optimize.h5 and optimised.yaml. Ctrl-C or SIGTERM saves the best so far; --resume carries on.",
              resume="hydrosize.optimize:resumable_run", stop="hydrosize.optimize.evaluator:request_stop",
              order=3, preflight="hydrosize.preflight:signal_runs")
