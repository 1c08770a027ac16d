"""The rig records of a ``calibrate`` section, read and checked (on the shared
reader, :func:`hydrosize.records.read_columns`)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hydrosize.errors import UserError
from hydrosize.records import read_columns
from hydrosize.specs.calibrate import COMMAND_LIMIT_V

__all__ = ["MIN_SAMPLES", "REST_S", "read_record", "read_records", "Record", "rest_position",
           "write_record_csv"]

# Fewer samples than this cannot carry a fit of several parameters.
MIN_SAMPLES = 16
# The start position is the mean of x over at most this much of the record's rest, s.
REST_S = 1.0


@dataclass
class Record:
    """One rig record ready to fit.

    Attributes
    ----------
    name : str
        Record name (default the file stem).
    source : str
        The file read.
    load_kg : float
        Attached mass, kg.
    initial_position_m : float
        Piston position at the start, m from mid-stroke.
    t_s : ndarray
        Time from the record's first sample, s.
    u_v : ndarray
        Pump command, V.
    measured : dict
        Channel (``x``, ``v``, ``p_A``, ``p_B``) -> measured samples (m, m/s, Pa).
    scales : dict
        Channel -> factor of its residual (1/noise or the weight), per channel unit.
    position_given : bool
        The section gave ``initial_position_m`` (else the first x sample, or the case's).
    exclude_s : list of (float, float)
        Time windows the section leaves out of the fit, s.
    cycles_s : list of (float, float)
        Windows where the record limit-cycles, found by the fit (:mod:`hydrosize.calibrate.cycles`), s.
    model_cycles_s : list of (float, float)
        Windows where the simulation limit-cycles and the record does not, found by the fit, s.
    """

    name: str
    source: str
    load_kg: float
    initial_position_m: float
    t_s: np.ndarray
    u_v: np.ndarray
    measured: dict = field(default_factory=dict)
    scales: dict = field(default_factory=dict)
    position_given: bool = False
    exclude_s: list = field(default_factory=list)
    cycles_s: list = field(default_factory=list)
    model_cycles_s: list = field(default_factory=list)

    @property
    def windows_s(self) -> list:
        """Every window left out of the fit: the section's, and the cycles found, merged."""
        from hydrosize.calibrate.cycles import merge_windows

        return merge_windows([*self.exclude_s, *self.cycles_s, *self.model_cycles_s])

    @property
    def channels(self) -> list:
        """The measured channels, in section order."""
        return list(self.measured)

    @property
    def size(self) -> int:
        """Residuals the record contributes: samples times channels."""
        return self.t_s.size * len(self.measured)


def read_record(item, base_dir=None, default_position_m: float = 0.0) -> Record:
    """Read and check one record of the section.

    Parameters
    ----------
    item : CalibrateRecord
        The record's entry in ``calibrate.records``.
    base_dir : path-like, optional
        Folder for a relative path.
    default_position_m : float
        Start position when the record neither gives one nor measures x, m.

    Raises
    ------
    UserError
        Naming the file and the problem: not found, a missing column, NaN or
        non-increasing time (with the data row), too few samples, a command
        beyond +/-10 V (with the data row).
    """
    names = {channel: spec.column or channel for channel, spec in item.channels.items()}
    path, data = read_columns(item.path, [item.time_column, item.input_column, *names.values()], item.hdf5_group,
                              base_dir, missing_hint=item.missing_hint)
    t = data[item.time_column]
    if t.size < MIN_SAMPLES:
        raise UserError(f"{path}: need at least {MIN_SAMPLES} samples, got {t.size}")
    u = data[item.input_column]
    beyond = np.abs(u) > COMMAND_LIMIT_V
    if beyond.any():
        row = int(np.argmax(beyond))
        raise UserError(f"{path}: command column {item.input_column!r} is {u[row]:g} V at data row {row + 1}, "
                        f"beyond the pump's +/-{COMMAND_LIMIT_V:g} V")
    measured = {channel: data[column] for channel, column in names.items()}
    if item.initial_position_m is not None:
        position = item.initial_position_m
    else:
        position = rest_position(t, u, measured["x"]) if "x" in measured else default_position_m
    return Record(name=item.name or path.stem, source=str(path), load_kg=item.load_kg,
                  initial_position_m=position, t_s=t - t[0], u_v=u, measured=measured,
                  scales={channel: spec.scale for channel, spec in item.channels.items()},
                  position_given=item.initial_position_m is not None,
                  exclude_s=[tuple(map(float, window)) for window in item.exclude_s])


def rest_position(t_s, u_v, x_m) -> float:
    """The start position a record's x samples give: their mean while the command keeps its
    first value (the piston still at rest), over at most :data:`REST_S`; the first sample when
    the command moves at once.

    One noisy sample is a poor start: the circuit's valves switch at positions and pressures
    that a start some tens of micrometres off moves by a whole step.

    Parameters
    ----------
    t_s : ndarray, shape (n,)
        Sample times, s (increasing).
    u_v : ndarray, shape (n,)
        Pump command at those times, V.
    x_m : ndarray, shape (n,)
        Measured piston position at those times, m.

    >>> import numpy as np
    >>> t = np.arange(6) * 0.1
    >>> rest_position(t, np.array([0, 0, 0, 1, 1, 1.0]), np.array([1, 3, 2, 9, 9, 9.0]))
    2.0
    """
    moved = np.flatnonzero(u_v != u_v[0])
    if not moved.size:  # a command held from the start need not be a rest (a step already applied)
        return float(x_m[0])
    end = moved[0]
    end = max(1, min(end, int(np.searchsorted(t_s, t_s[0] + REST_S))))
    return float(np.mean(x_m[:end]))


def read_records(settings, base_dir=None, default_position_m: float = 0.0) -> list:
    """Every record of a ``calibrate`` section, in order (see :func:`read_record`).

    Parameters
    ----------
    settings : CalibrateSpec
        The case's ``calibrate`` section; its ``records`` are read.
    base_dir : path-like, optional
        Folder for relative record paths (the spec's folder).
    default_position_m : float
        Start position of a record that neither gives one nor measures x, m.

    Raises
    ------
    UserError
        A bad file, or two records with the same name.
    """
    records = [read_record(item, base_dir, default_position_m) for item in settings.records]
    names = [record.name for record in records]
    duplicated = sorted({n for n in names if names.count(n) > 1})
    if duplicated:
        raise UserError(f"calibrate.records: two records named {duplicated[0]!r}; give them distinct names")
    return records


def write_record_csv(path, t_s, u_v, channels: dict):
    """Write a record as CSV with columns ``t, u`` and the channels (for the rig's
    exchange, tests and benchmarks); return its path.

    Parameters
    ----------
    path : path-like
        The CSV file written (overwritten if it exists).
    t_s : array_like, shape (n,)
        Sample times, s (column ``t``).
    u_v : array_like, shape (n,)
        Pump command, V (column ``u``).
    channels : dict
        Column name (a channel: ``x``, ``v``, ``p_A``, ``p_B``) -> its samples, shape (n,), in its unit.
    """
    from pathlib import Path

    path = Path(path)
    data = np.column_stack([t_s, u_v, *channels.values()])
    np.savetxt(path, data, delimiter=",", header=",".join(["t", "u", *channels]), comments="", fmt="%.10g")
    return path
