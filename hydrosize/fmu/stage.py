"""The ``export-fmu`` stage's registry entry (collected by :mod:`hydrosize.stages`)."""
from hydrosize.entries import CIRCUIT_SECTIONS, Stage

__all__ = ["STAGE"]

STAGE = Stage(name="export-fmu", section=None, runner="hydrosize.fmu:export_fmu", result="hydrosize.fmu:FmuExport",
              artefact="circuit.fmu", kind="fmu", inputs=(), reads=CIRCUIT_SECTIONS + ("signal",),
              docs="docs/fmu.md", title="FMU",
              help="Export the case's circuit as an FMI 2.0 co-simulation FMU (checked against simulate first).",
              in_pipeline=False, parallel=False, order=1.5, preflight="hydrosize.preflight:signal_runs")
