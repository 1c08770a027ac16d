"""``simulate``: the nonlinear circuit run on a case's command (:func:`simulate`),
its result (:class:`SimulationResult`), artefact (``sim.h5``) and figure."""
from hydrosize.lazy import exports

# Imported when first used: importing the package loads none of them (numba, h5py).
__getattr__, __dir__, __all__ = exports(__name__, {
    "SERIES_UNITS": ".result",
    "SimulationResult": ".result",
    "VALVES": ".run",
    "command_grid": ".run",
    "divergence": ".run",
    "run_kernel": ".run",
    "simulate": ".run",
})
