"""Measured records: named columns of a CSV or HDF5 file, checked (time
finite and strictly increasing, no missing values), for every stage that
reads rig data (identify's measured records, calibrate's records)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from hydrosize.errors import UserError

__all__ = ["MAX_RECORD_MAGNITUDE", "read_columns"]


def _resolve(path, base_dir) -> Path:
    path = Path(path)
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    return path


# No measurement in SI units comes near this (a pressure of 1 TPa is 1e12); beyond it squares overflow.
MAX_RECORD_MAGNITUDE = 1e15


def _read_csv_columns(path: Path, wanted: list[str]) -> dict:
    import csv

    # utf-8-sig: a byte-order mark (spreadsheets write one) is not part of the first column's name.
    with open(path, encoding="utf-8-sig", newline="") as handle:
        reader = csv.reader(handle)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise UserError(f"{path}: the file is empty") from None
        except (UnicodeDecodeError, csv.Error):
            raise UserError(f"{path}: not a CSV text file (UTF-8, a header row of column names)") from None
        missing = [c for c in wanted if c not in header]
        if len(missing) == len(wanted):
            # No column it should have: likely not a record at all, so its first line is not echoed.
            raise UserError(f"{path}: no column {', '.join(repr(c) for c in wanted)}: not a record with a header "
                            f"row naming them ({len(header)} field(s) in its first line)")
        if missing:
            raise UserError(f"{path}: missing column(s) {', '.join(repr(c) for c in missing)} "
                            f"(found: {', '.join(repr(h) for h in header[:20])}{', ...' if len(header) > 20 else ''})")
        twice = [c for c in wanted if header.count(c) > 1]
        if twice:
            raise UserError(f"{path}: column {twice[0]!r} is named {header.count(twice[0])} times in the header "
                            f"(fields {', '.join(str(i + 1) for i, h in enumerate(header) if h == twice[0])}); "
                            f"which is meant is not clear")
        index = [header.index(c) for c in wanted]
        rows = []
        try:
            for line_number, row in enumerate(reader, start=2):
                if not row or all(not cell.strip() for cell in row):
                    continue
                try:
                    rows.append([float(row[i]) if row[i].strip() else np.nan for i in index])
                except (ValueError, IndexError):
                    raise UserError(f"{path}: line {line_number} is not numeric in columns "
                                    f"{', '.join(wanted)}") from None
        except (UnicodeDecodeError, csv.Error):
            raise UserError(f"{path}: not a CSV text file (UTF-8) past its header row") from None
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
        out = {}
        for c in wanted:
            if not isinstance(g[c], h5py.Dataset):
                raise UserError(f"{path}: {group.rstrip('/')}/{c} is a group, not a dataset of the column")
            try:
                out[c] = np.asarray(g[c][()], dtype=float)
            except (TypeError, ValueError, OSError):
                raise UserError(f"{path}: dataset {c!r} is not numbers (dtype {g[c].dtype})") from None
        return out


def read_columns(path, columns, hdf5_group="/", base_dir=None, missing_hint: str = "") -> tuple:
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
    missing_hint : str, optional
        Said after "not found" when the file is missing (how to make it).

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
        raise UserError(f"{path}: measured record not found" + (f"; {missing_hint}" if missing_hint else ""))
    wanted = list(dict.fromkeys(columns))
    if path.suffix.lower() in (".h5", ".hdf5"):
        data = _read_hdf5_columns(path, wanted, hdf5_group)
    else:
        data = _read_csv_columns(path, wanted)
    for column in wanted:
        values = np.asarray(data[column], dtype=float)
        if values.ndim != 1:
            raise UserError(f"{path}: column {column!r} has shape {values.shape}; a record's column is one series")
        bad = ~np.isfinite(values)
        if bad.any():
            row = int(np.argmax(bad))
            what = "an infinite value" if np.isinf(values[row]) else "a NaN or missing value"
            raise UserError(f"{path}: column {column!r} has {what} at data row {row + 1}; every value must be "
                            f"a finite number")
        huge = np.abs(values) > MAX_RECORD_MAGNITUDE
        if huge.any():
            row = int(np.argmax(huge))
            raise UserError(f"{path}: column {column!r} holds {values[row]:.3g} at data row {row + 1}; no measured "
                            f"value is beyond {MAX_RECORD_MAGNITUDE:.0e} in SI units (a unit or export slip?)")
    steps = np.diff(data[wanted[0]])
    if np.any(steps <= 0):
        raise UserError(f"{path}: time column {wanted[0]!r} is not strictly increasing (at data row "
                        f"{int(np.argmax(steps <= 0)) + 2})")
    return path, data
