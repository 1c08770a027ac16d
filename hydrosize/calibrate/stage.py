"""The ``calibrate`` stage's registry entry (collected by :mod:`hydrosize.stages`)."""
from hydrosize.entries import CIRCUIT_SECTIONS, Stage

__all__ = ["STAGE"]

STAGE = Stage(name="calibrate", section="calibrate", runner="hydrosize.calibrate:calibrate_model",
              result="hydrosize.calibrate:CalibrationResult", artefact="calibrate.h5", kind="calibration", inputs=(),
              reads=CIRCUIT_SECTIONS + ("calibrate",), docs="docs/calibrate.md", title="Calibration",
              help="Calibrate the circuit: fit unknown physical parameters to rig records by weighted least squares, "
                   "with 95 % intervals, correlations and identifiability flags; writes calibrate.h5 and "
                   "calibrated.yaml.",
              order=2, preflight="hydrosize.preflight:record_runs")
