"""What every artefact shares, by concern: files written whole or not at all
(:mod:`~hydrosize.artefacts.files`), the HDF5 provenance, kind check and dataset helpers
(:mod:`~hydrosize.artefacts.hdf5`), the controllers' layout
(:mod:`~hydrosize.artefacts.transfer`) and the base of every stage's result
(:mod:`~hydrosize.artefacts.result`).

Each stage owns its layout (``<stage>/artefact.py``) and its figures (``<stage>/plots.py``);
its result (a :class:`StageResult`) has ``write(path)``, ``read(path)`` returning the same
type, and ``plot(name)`` returning a matplotlib Figure. Imported when first used: writing a
YAML file through :func:`atomic_path` loads no h5py.
"""
from hydrosize.lazy import exports

__getattr__, __dir__, __all__ = exports(__name__, {
    "atomic_path": ".files", "file_sha256": ".files", "remove_stray_temporaries": ".files", "save_figure": ".files",
    "ARTEFACT_SCHEMA_VERSION": ".hdf5", "artefact_image": ".hdf5", "PROVENANCE_ONLY": ".hdf5", "contents": ".hdf5",
    "handed_on_matches": ".hdf5", "open_artefact": ".hdf5", "provenance": ".hdf5", "put_dataset": ".hdf5",
    "put_texts": ".hdf5", "read_spec": ".hdf5", "same_contents": ".hdf5", "spec_from_yaml": ".hdf5",
    "text": ".hdf5", "texts": ".hdf5", "write_artefact": ".hdf5",
    "put_transfer_function": ".transfer", "read_transfer_function": ".transfer",
    "StageResult": ".result", "named": ".result",
})
