"""hydrosize: size, identify and control pump-controlled single-rod hydraulic actuators."""
from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("hydrosize")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

from hydrosize.specs import CaseSpec, LoadedCase, load_case  # noqa: E402
from hydrosize.simulation import SimulationResult, simulate  # noqa: E402

__all__ = ["CaseSpec", "LoadedCase", "SimulationResult", "load_case", "simulate", "__version__"]
