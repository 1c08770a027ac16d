"""``calibrate``: the circuit's unknown physical parameters (pump lag, line
volumes, leakage, friction, bulk modulus, ...) estimated from rig records by
weighted nonlinear least squares on the simulator (:func:`calibrate`), with
intervals, correlations and identifiability flags; its result
(:class:`CalibrationResult`), artefact (``calibrate.h5`` and
``calibrated.yaml``) and figures; :func:`with_calibrated_circuit` hands the
estimates to other stages.
"""
from hydrosize.calibrate.result import CalibrationResult, RecordFit
from hydrosize.calibrate.run import calibrate, with_calibrated_circuit

__all__ = ["CalibrationResult", "RecordFit", "calibrate", "with_calibrated_circuit"]
