"""The ``simulate`` stage's registry entry (collected by :mod:`hydrosize.stages`)."""
from hydrosize.entries import CIRCUIT_SECTIONS, Stage

__all__ = ["STAGE"]

STAGE = Stage(name="simulate", section=None, runner="hydrosize.simulation:simulate",
              result="hydrosize.simulation:SimulationResult", artefact="sim.h5", kind="simulation", inputs=(),
              reads=CIRCUIT_SECTIONS + ("signal",), docs="docs/simulate.md", title="Simulation",
              help="Simulate a case on the nonlinear circuit and write a simulation artefact.", in_pipeline=False,
              parallel=False,
              order=1, preflight="hydrosize.preflight:signal_runs")
