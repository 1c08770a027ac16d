"""The identification experiments: chirps on the nonlinear model over loads x
amplitudes, or measured records read from CSV/HDF5 files.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from hydrosize.errors import UserError


@dataclass
class ExperimentRecord:
    """One experiment's time histories.

    Attributes
    ----------
    name : str
        Case name (``m245kg_u2.68V``; the asymmetric chirp ``m245kg_u+2.68-2.28V``).
    t_s, u_v, v_m_s : ndarray
        Time (s), pump command (V), piston velocity (m/s).
    attached_mass_kg, amplitude_v, negative_amplitude_v : float or None
        Experiment settings (None where a measured record does not say).
    source : str
        ``model`` or the file read.
    error : str
        Why the experiment gave no record (a diverged simulation); empty if it did.
    """

    name: str
    t_s: np.ndarray
    u_v: np.ndarray
    v_m_s: np.ndarray
    attached_mass_kg: Optional[float] = None
    amplitude_v: Optional[float] = None
    negative_amplitude_v: Optional[float] = None
    source: str = "model"
    error: str = ""


@dataclass
class PlannedExperiment:
    """A chirp experiment on the model: the case spec to simulate and its labels."""

    name: str
    spec: object
    attached_mass_kg: float
    amplitude_v: float
    negative_amplitude_v: Optional[float]


def case_name(mass_kg: float, amplitude_v: float, negative_amplitude_v: Optional[float] = None) -> str:
    """``m<mass>kg_u<amplitude>V``, or ``m<mass>kg_u+<a>-<b>V`` for an asymmetric chirp."""
    if negative_amplitude_v is None:
        return f"m{mass_kg:g}kg_u{amplitude_v:g}V"
    return f"m{mass_kg:g}kg_u+{amplitude_v:g}-{negative_amplitude_v:g}V"


def plan(spec) -> list[PlannedExperiment]:
    """The grid of a case spec's ``identify`` section: loads x amplitudes, then the asymmetric chirp.

    Parameters
    ----------
    spec : CaseSpec
        With an ``identify`` section.

    Returns
    -------
    list of PlannedExperiment
        In grid order (loads outer, amplitudes inner).
    """
    settings = spec.identify
    chirp = settings.chirp.model_dump()
    grid = [(m, a, None) for m in settings.loads_kg for a in settings.amplitudes_v]
    if settings.asymmetric is not None:
        asym = settings.asymmetric
        mass = spec.load.attached_mass_kg if asym.attached_mass_kg is None else asym.attached_mass_kg
        grid.append((mass, asym.amplitude_v, asym.negative_amplitude_v))
    planned = []
    for mass, amplitude, negative in grid:
        data = spec.model_dump(mode="json")
        data.pop("identify")
        data.pop("optimize", None)
        data["load"]["attached_mass_kg"] = mass
        data["signal"] = {**chirp, "amplitude_v": amplitude, "negative_amplitude_v": negative}
        planned.append(PlannedExperiment(case_name(mass, amplitude, negative), type(spec).model_validate(data),
                                         mass, amplitude, negative))
    return planned


def run_planned(item: PlannedExperiment) -> ExperimentRecord:
    """Simulate one planned experiment (a worker's task); a diverged run is returned with its error."""
    from hydrosize.simulation import simulate

    try:
        result = simulate(item.spec)
    except UserError as error:
        empty = np.zeros(0)
        return ExperimentRecord(item.name, empty, empty, empty, item.attached_mass_kg, item.amplitude_v,
                                item.negative_amplitude_v, "model", str(error))
    return ExperimentRecord(item.name, result.t, result.u, result.v, item.attached_mass_kg, item.amplitude_v,
                            item.negative_amplitude_v, "model")


def _resolve(path, base_dir) -> Path:
    path = Path(path)
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    return path


def _read_csv_columns(path: Path, wanted: list[str]) -> dict:
    import csv

    with open(path, encoding="utf-8", newline="") as handle:
        reader = csv.reader(handle)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise UserError(f"{path}: the file is empty") from None
        missing = [c for c in wanted if c not in header]
        if missing:
            raise UserError(f"{path}: missing column(s) {', '.join(repr(c) for c in missing)} "
                            f"(found: {', '.join(header)})")
        index = [header.index(c) for c in wanted]
        rows = []
        for line_number, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            try:
                rows.append([float(row[i]) if row[i].strip() else np.nan for i in index])
            except (ValueError, IndexError):
                raise UserError(f"{path}: line {line_number} is not numeric in columns "
                                f"{', '.join(wanted)}") from None
    data = np.array(rows, dtype=float).reshape(-1, len(wanted))
    return {c: data[:, k] for k, c in enumerate(wanted)}


def _read_hdf5_columns(path: Path, wanted: list[str], group: str) -> dict:
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError:
        raise UserError(f"{path}: not an HDF5 file") from None
    with f:
        if group not in f:
            raise UserError(f"{path}: no group {group!r}")
        g = f[group]
        missing = [c for c in wanted if c not in g]
        if missing:
            raise UserError(f"{path}: missing dataset(s) {', '.join(repr(c) for c in missing)} in {group!r} "
                            f"(found: {', '.join(g)})")
        return {c: np.asarray(g[c], dtype=float).ravel() for c in wanted}


def read_columns(path, columns, hdf5_group="/", base_dir=None) -> tuple:
    """Read and check named columns of a measured record (CSV or HDF5 by extension).

    Parameters
    ----------
    path : path-like
        ``.csv`` with a header row, or ``.h5``/``.hdf5`` with one dataset per column.
    columns : list of str
        The columns wanted, time (s) first.
    hdf5_group : str
        HDF5 group holding the datasets.
    base_dir : path-like, optional
        Folder for a relative ``path``.

    Returns
    -------
    (Path, dict)
        The file read and ``{column: ndarray}``.

    Raises
    ------
    UserError
        Naming the file and the problem: not found, missing columns, NaN or
        missing values (with the data row), time not strictly increasing
        (with the data row).
    """
    path = _resolve(path, base_dir)
    if not path.is_file():
        raise UserError(f"{path}: measured record not found")
    wanted = list(dict.fromkeys(columns))
    if path.suffix.lower() in (".h5", ".hdf5"):
        data = _read_hdf5_columns(path, wanted, hdf5_group)
    else:
        data = _read_csv_columns(path, wanted)
    for column in wanted:
        bad = ~np.isfinite(data[column])
        if bad.any():
            raise UserError(f"{path}: column {column!r} has NaN or missing values (first at data row "
                            f"{int(np.argmax(bad)) + 1})")
    steps = np.diff(data[wanted[0]])
    if np.any(steps <= 0):
        raise UserError(f"{path}: time column {wanted[0]!r} is not strictly increasing (at data row "
                        f"{int(np.argmax(steps <= 0)) + 2})")
    return path, data


def read_record(path, time_column="t", input_column="u", output_column="v", hdf5_group="/",
                base_dir=None, name=None) -> ExperimentRecord:
    """Read and check one measured record (CSV or HDF5 by extension).

    Parameters
    ----------
    path : path-like
        ``.csv`` with a header row, or ``.h5``/``.hdf5`` with one dataset per column.
    time_column, input_column, output_column : str
        Names of time (s), command (V) and velocity (m/s).
    hdf5_group : str
        HDF5 group holding the datasets.
    base_dir : path-like, optional
        Folder for a relative ``path``.
    name : str, optional
        Case name; default the file stem.

    Returns
    -------
    ExperimentRecord

    Raises
    ------
    UserError
        Naming the file and the problem: not found, missing columns, too few
        rows, NaN or infinite values, time not strictly increasing or not
        uniformly sampled.
    """
    from hydrosize.identify.frf import uniform_record

    path, columns = read_columns(path, [time_column, input_column, output_column], hdf5_group, base_dir)
    uniform_record(columns[time_column], columns[input_column], columns[output_column], source=str(path))
    return ExperimentRecord(name or path.stem, columns[time_column], columns[input_column], columns[output_column],
                            source=str(path))


def read_measured(measured, base_dir=None) -> list[ExperimentRecord]:
    """Read every record of an ``identify.measured`` section, in file order.

    Raises
    ------
    UserError
        A bad file (see :func:`read_record`) or two records with the same name.
    """
    records = []
    for item in measured.files:
        record = read_record(item.path, measured.time_column, measured.input_column, measured.output_column,
                             measured.hdf5_group, base_dir, item.name)
        record.attached_mass_kg, record.amplitude_v = item.attached_mass_kg, item.amplitude_v
        records.append(record)
    names = [r.name for r in records]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise UserError(f"identify.measured: two records named {duplicated[0]!r}; give them distinct names")
    return records


def write_record_csv(path, record: ExperimentRecord, columns=("t", "u", "v")) -> Path:
    """Write a record as CSV (for exchanging with the rig, and for tests)."""
    path = Path(path)
    data = np.column_stack([record.t_s, record.u_v, record.v_m_s])
    np.savetxt(path, data, delimiter=",", header=",".join(columns), comments="", fmt="%.10g")
    return path
