"""HDF5 artefacts: self-describing, written atomically, read with kind and
version checks.

Every artefact has the root attributes ``kind``, ``schema_version``,
``hydrosize_version``, ``created_utc``, ``spec_yaml`` (the resolved spec)
and ``spec_sha256``; every dataset has a ``units`` attribute.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

from hydrosize import __version__
from hydrosize.errors import UserError
from hydrosize.simulation import SERIES_UNITS, SimulationResult

ARTEFACT_SCHEMA_VERSION = 1


@contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; move it onto ``path`` only if
    the block finishes, so an interrupted write never leaves a half file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(handle)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def provenance(kind: str, spec_yaml: str) -> dict:
    """The root attributes every artefact carries."""
    return {
        "kind": kind,
        "schema_version": ARTEFACT_SCHEMA_VERSION,
        "hydrosize_version": __version__,
        "created_utc": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "spec_yaml": spec_yaml,
        "spec_sha256": hashlib.sha256(spec_yaml.encode("utf-8")).hexdigest(),
    }


def _write_series(group, result: SimulationResult, spec):
    for name, unit in SERIES_UNITS.items():
        data = getattr(result, name)
        dataset = group.create_dataset(name, data=data, compression="gzip", shuffle=True)
        dataset.attrs["units"] = unit
    group["jerk"].attrs["sample_rate_hz"] = spec.solver.output_rate_hz
    group["jerk"].attrs["filter"] = spec.metrics.jerk_filter
    group["jerk"].attrs["cutoff_hz"] = spec.metrics.jerk_cutoff_hz
    group["jerk"].attrs["filter_order"] = spec.metrics.jerk_filter_order
    group["jerk"].attrs["method"] = "zero-phase Butterworth on a(t), then central differences"
    valves = group.create_group("valves")
    valves.attrs["description"] = "opening area of each valve"
    for name, area in result.valves.items():
        valves.create_dataset(name, data=area, compression="gzip", shuffle=True).attrs["units"] = "m^2"


def write_simulation(path, result: SimulationResult, spec) -> Path:
    """Write a ``kind='simulation'`` artefact atomically and return its path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance("simulation", spec.to_yaml()))
            f.attrs["rms_jerk"] = result.rms_jerk
            f.attrs["rms_jerk_units"] = "m/s^3"
            f.attrs["configuration"] = result.configuration
            f.attrs["solver_method"] = spec.method
            if spec.method == "trbdf2":
                f.attrs["solver_rtol"] = spec.rtol
            f.attrs["step_s"] = spec.step_s
            f.attrs["output_rate_hz"] = spec.solver.output_rate_hz
            f.attrs["wall_time_s"] = result.wall_time_s
            _write_series(f, result, spec)
    return path


def open_artefact(path, kind: str) -> h5py.File:
    """Open an artefact for reading, checking that it is of ``kind`` and of a
    schema version this hydrosize reads; raise :class:`UserError` otherwise."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: artefact not found")
    try:
        f = h5py.File(path, "r")
    except OSError:
        raise UserError(f"{path}: not an HDF5 file") from None
    found = f.attrs.get("kind")
    version = f.attrs.get("schema_version")
    if found != kind:
        f.close()
        raise UserError(f"{path}: expected a '{kind}' artefact, found kind={found!r}")
    if version != ARTEFACT_SCHEMA_VERSION:
        f.close()
        raise UserError(f"{path}: artefact schema_version {version!r} is not supported "
                        f"(this hydrosize reads {ARTEFACT_SCHEMA_VERSION})")
    return f


def read_simulation(path) -> SimulationResult:
    """Read a simulation artefact back into a :class:`SimulationResult`."""
    with open_artefact(path, "simulation") as f:
        series = {name: np.asarray(f[name]) for name in SERIES_UNITS}
        valves = {name: np.asarray(data) for name, data in f["valves"].items()}
        return SimulationResult(**series, valves=valves, configuration=int(f.attrs["configuration"]),
                                rms_jerk=float(f.attrs["rms_jerk"]),
                                wall_time_s=float(f.attrs["wall_time_s"]))
