"""``simulate``: the nonlinear circuit run on a case's command (:func:`simulate`),
its result (:class:`SimulationResult`), artefact (``sim.h5``) and figure."""
from hydrosize.simulation.result import SERIES_UNITS, SimulationResult
from hydrosize.simulation.run import VALVES, command_grid, run_kernel, simulate

__all__ = ["SERIES_UNITS", "VALVES", "SimulationResult", "command_grid", "run_kernel", "simulate"]
