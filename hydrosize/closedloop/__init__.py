"""``closed-loop``: the designed controller and prefilter, sampled, on the
nonlinear circuit (sections 6.3, 6.6): :func:`run_closed_loop`, its result
(:class:`ClosedLoopResult`), artefact (``closed_loop.h5``) and figure."""
from hydrosize.lazy import exports

# Imported when first used: importing the package loads none of them (numba, h5py).
__getattr__, __dir__, __all__ = exports(__name__, {
    "ClosedLoopResult": ".result",
    "ClosedLoopRun": ".result",
    "SampledController": ".result",
    "run_closed_loop": ".run",
    "sampled_controller": ".run",
})
