"""``export-fmu``: a case's circuit as an FMI 2.0 co-simulation FMU (:func:`export_fmu`), its
result (:class:`FmuExport`, whose artefact is the FMU), the co-simulation its ``doStep`` runs
(:class:`CoSimulation`) and the slave pythonfmu wraps (:mod:`hydrosize.fmu.slave`)."""
from hydrosize.lazy import exports

# Imported when first used: importing the package loads none of them (numba, h5py, pythonfmu).
__getattr__, __dir__, __all__ = exports(__name__, {
    "CoSimulation": ".runtime",
    "FmuExport": ".result",
    "export_fmu": ".run",
    "parameter_paths": ".runtime",
})
