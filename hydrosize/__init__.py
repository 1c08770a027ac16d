"""hydrosize: size, identify and control pump-controlled single-rod hydraulic actuators.

The library API (``load_case`` and the stages' run functions and results:
``simulate``, ``size_valves``, ``design_qft``, ``run_closed_loop``;
``hydrosize.identify.identify``) is imported lazily so the command line starts fast for
``--version``, ``validate`` and ``schema``.
"""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("hydrosize")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

# Every stage's run function and result type, and the spec entry points
# (identify's run function is hydrosize.identify.identify: the package has its name).
_LAZY = {"CaseSpec": "hydrosize.specs", "LoadedCase": "hydrosize.specs", "load_case": "hydrosize.specs",
         "simulate": "hydrosize.simulation", "SimulationResult": "hydrosize.simulation",
         "size_valves": "hydrosize.optimize", "ValveSizingResult": "hydrosize.optimize",
         "IdentificationResult": "hydrosize.identify",
         "design_qft": "hydrosize.qft", "QftResult": "hydrosize.qft",
         "run_closed_loop": "hydrosize.closedloop", "ClosedLoopResult": "hydrosize.closedloop"}

__all__ = [*_LAZY, "__version__"]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'hydrosize' has no attribute {name!r}")
