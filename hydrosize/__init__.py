"""hydrosize: size, identify and control pump-controlled single-rod hydraulic actuators.

The library API (``load_case``, ``simulate``) is imported lazily so the
command line starts fast for ``--version``, ``validate`` and ``schema``.
"""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("hydrosize")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["CaseSpec", "LoadedCase", "SimulationResult", "load_case", "simulate", "__version__"]

_LAZY = {"CaseSpec": "hydrosize.specs", "LoadedCase": "hydrosize.specs", "load_case": "hydrosize.specs",
         "SimulationResult": "hydrosize.simulation", "simulate": "hydrosize.simulation"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'hydrosize' has no attribute {name!r}")
