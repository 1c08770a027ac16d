"""``calibrate``: the circuit's unknown physical parameters (pump lag, line
volumes, leakage, friction, bulk modulus, ...) estimated from rig records by
weighted nonlinear least squares on the simulator (:func:`calibrate_model`), with
intervals, correlations and identifiability flags; its result
(:class:`CalibrationResult`), artefact (``calibrate.h5`` and
``calibrated.yaml``) and figures; :func:`with_calibrated_circuit` hands the
estimates to other stages.
"""
from hydrosize.lazy import exports

# Imported when first used: importing the package loads none of them (numba, h5py).
__getattr__, __dir__, __all__ = exports(__name__, {
    "CalibrationResult": ".result",
    "RecordFit": ".result",
    "calibrate_model": ".run",
    "with_calibrated_circuit": ".run",
})
