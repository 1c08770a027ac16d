"""The identification experiments: chirps on the nonlinear model over loads x
amplitudes, or measured records read from CSV/HDF5 files.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from hydrosize.errors import UserError
from hydrosize.records import read_columns

__all__ = ["STROKE_RESERVE", "case_name", "check_covers_band", "ExperimentRecord", "one_directional",
           "OperatingCondition", "plan", "PlannedExperiment", "read_measured", "read_record",
           "run_linearised", "run_planned", "write_record_csv"]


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
    """A chirp experiment on the model: the case spec to simulate and its labels.

    Attributes
    ----------
    name : str
        Case name (:func:`case_name`, with ``_<direction>`` for a one-directional experiment,
        or ``m<mass>kg_<direction>_linearised`` for a linearised one).
    spec : CaseSpec
        The case to simulate: the grid's load and chirp set, without the ``identify`` and
        ``optimize`` sections.
    attached_mass_kg : float
        Attached mass of the experiment, kg.
    amplitude_v : float
        Chirp amplitude, V (the positive half-wave's for the asymmetric chirp).
    negative_amplitude_v : float or None
        Negative half-wave amplitude of the asymmetric chirp, V; None for a symmetric chirp.
    skip_s : float
        The record starts at this time, s: a one-directional experiment's run-up is left out
        (0 otherwise).
    operating : OperatingCondition or None
        For a linearised experiment, where the model is frozen; None runs the nonlinear model.
    """

    name: str
    spec: object
    attached_mass_kg: float
    amplitude_v: float
    negative_amplitude_v: Optional[float]
    skip_s: float = 0.0  # the record starts here: a one-directional experiment's run-up is left out
    operating: Optional["OperatingCondition"] = None  # a linearised experiment: where the model is frozen


@dataclass(frozen=True)
class OperatingCondition:
    """Where a linearised experiment freezes the model (``identify.linearised``).

    Attributes
    ----------
    direction : str
        ``extension`` or ``retraction``.
    position_m : float
        Piston position of the linearisation, m from mid-stroke.
    mean_speed_m_s : float
        Mean speed the constant command aims to hold, m/s.
    stroke_margin_m : float
        The run to the position starts this far from the far end stop, m.
    """

    direction: str
    position_m: float
    mean_speed_m_s: float
    stroke_margin_m: float


def case_name(mass_kg: float, amplitude_v: float, negative_amplitude_v: Optional[float] = None) -> str:
    """``m<mass>kg_u<amplitude>V``, or ``m<mass>kg_u+<a>-<b>V`` for an asymmetric chirp.

    Parameters
    ----------
    mass_kg : float
        Attached mass, kg.
    amplitude_v : float
        Chirp amplitude, V (the positive half-wave's for an asymmetric chirp).
    negative_amplitude_v : float, optional
        Negative half-wave amplitude, V; None (default) for a symmetric chirp.
    """
    if negative_amplitude_v is None:
        return f"m{mass_kg:g}kg_u{amplitude_v:g}V"
    return f"m{mass_kg:g}kg_u+{amplitude_v:g}-{negative_amplitude_v:g}V"


# The part of the travel a one-directional chirp plans to use.
STROKE_RESERVE = 0.85


def one_directional(spec, settings, amplitude_v):
    """The signal and initial position of a one-directional experiment (``identify.direction``).

    The chirp rides on the command that holds ``mean_speed_m_s`` (``v A / k_pmp``, the
    pump feeding the cap side extending and the rod side retracting), the pump's dead
    band compensated; it starts ``stroke_margin_m`` from the far end stop and is cut to
    :data:`STROKE_RESERVE` of the time the stroke allows. The record leaves out the first ``run_up_s``, where the
    actuator accelerates from rest to the mean speed (under the chirp's fade-in).

    Parameters
    ----------
    spec : CaseSpec
        The case: its actuator's stroke and areas and its pump's flow gain.
    settings : IdentifySpec
        The case's ``identify`` section: ``direction``, ``mean_speed_m_s``, ``stroke_margin_m``
        and the chirp's ``duration_s``.
    amplitude_v : float
        Chirp amplitude, V; must be below the offset command.

    Returns
    -------
    offset_v, position_m, duration_s : float

    Raises
    ------
    UserError
        An amplitude that would reverse the command (the velocity would change sign).
    """
    circuit = spec.circuit
    sign = 1.0 if settings.direction == "extension" else -1.0
    area = circuit.actuator.cap_area_m2 if sign > 0 else circuit.actuator.rod_side_area_m2
    offset_v = sign * settings.mean_speed_m_s * area / circuit.pump.flow_gain_m3_s_per_v
    if amplitude_v >= abs(offset_v):
        raise UserError(f"identify.amplitudes_v: {amplitude_v:g} V would reverse the command of a one-directional "
                        f"experiment: {settings.mean_speed_m_s:g} m/s needs {abs(offset_v):.3g} V, so each amplitude "
                        f"must lie below it (about half keeps the velocity's sign through the resonance)")
    travel_m = circuit.actuator.stroke_m - 2 * settings.stroke_margin_m
    if travel_m <= 0:
        raise UserError(f"identify.stroke_margin_m: {settings.stroke_margin_m:g} m leaves no stroke to travel")
    position_m = -sign * (circuit.actuator.stroke_m / 2 - settings.stroke_margin_m)
    # A reserve for the mean speed's error and the chirp's excursions: without it a run reached the end stop.
    return offset_v, position_m, min(settings.chirp.duration_s, STROKE_RESERVE * travel_m / settings.mean_speed_m_s)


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
    if settings.linearised:
        return _plan_linearised(spec)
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
        name = case_name(mass, amplitude, negative)
        if settings.direction is not None:
            offset_v, position_m, duration_s = one_directional(spec, settings, amplitude)
            data["signal"].update(offset_v=offset_v, duration_s=duration_s,
                                  dead_band_compensation_v=spec.circuit.pump.input_dead_band_v)
            data["initial"]["position_m"] = position_m
            name = f"{name}_{settings.direction}"
        skip_s = settings.run_up_s if settings.direction is not None else 0.0
        planned.append(PlannedExperiment(name, type(spec).model_validate(data), mass, amplitude, negative, skip_s))
    return planned


def _plan_linearised(spec) -> list[PlannedExperiment]:
    settings = spec.identify
    directions = [settings.direction] if settings.direction is not None else ["extension", "retraction"]
    amplitude = settings.amplitudes_v[0]
    half_travel_m = spec.circuit.actuator.stroke_m / 2 - settings.stroke_margin_m
    for position_m in settings.operating_positions_m:
        if abs(position_m) >= half_travel_m:
            raise UserError(f"identify.operating_positions_m: {position_m:g} m must lie inside the travel "
                            f"±{half_travel_m:g} m (the stroke less stroke_margin_m at each end)")
    planned = []
    for mass in settings.loads_kg:
        for direction in directions:
            for position_m in settings.operating_positions_m:
                data = spec.model_dump(mode="json")
                data.pop("identify")
                data.pop("optimize", None)
                data["load"]["attached_mass_kg"] = mass
                data["signal"] = {**settings.chirp.model_dump(), "amplitude_v": amplitude}
                name = f"m{mass:g}kg_{direction}_linearised"
                if settings.operating_positions_m != [0.0]:
                    name += f"_x{1000 * position_m:+g}mm"
                operating = OperatingCondition(direction, position_m, settings.mean_speed_m_s, settings.stroke_margin_m)
                planned.append(PlannedExperiment(name, type(spec).model_validate(data), mass, amplitude, None,
                                                 operating=operating))
    return planned


def run_linearised(item: PlannedExperiment) -> ExperimentRecord:
    """The chirp on the model linearised about the item's operating point; the record is
    the operating point's command and velocity plus the chirp and the linear response.

    A motion that is not steady there (the circuit oscillates, or is still accelerating)
    gives no record: its error says so.

    Parameters
    ----------
    item : PlannedExperiment
        A linearised experiment (its ``operating`` is set).
    """
    from hydrosize.identify.linearise import linearise, operating_point
    from hydrosize.sim import signals

    spec, where = item.spec, item.operating
    labels = (item.attached_mass_kg, item.amplitude_v, None, "linearisation")
    try:
        point = operating_point(spec, where.direction, where.mean_speed_m_s, where.position_m, where.stroke_margin_m)
    except UserError as error:
        empty = np.zeros(0)
        return ExperimentRecord(item.name, empty, empty, empty, *labels, str(error))
    if not point.steady:
        empty = np.zeros(0)
        return ExperimentRecord(item.name, empty, empty, empty, *labels,
                                f"no steady operating point: {point.describe()}; a linearisation there stands for "
                                f"nothing (a faster mean_speed_m_s may hold the motion)")
    dt_s = 1.0 / spec.solver.output_rate_hz
    t_s = np.arange(int(round(signals.duration_s(spec.signal) / dt_s)) + 1) * dt_s
    model = linearise(point)
    growth = float(np.linalg.eigvals(model.A).real.max())
    if growth * t_s[-1] > 1.0:   # a mode that grows by e or more over the chirp: no linear plant
        empty = np.zeros(0)
        return ExperimentRecord(item.name, empty, empty, empty, *labels,
                                f"the circuit linearised at {point.describe()} is unstable (a mode growing at "
                                f"{growth:.3g} 1/s): no linear family there")
    du_v = signals.sample(spec.signal, t_s)
    dv_m_s = model.simulate(dt_s, du_v)
    return ExperimentRecord(item.name, t_s, point.command_v + du_v, point.velocity_m_s + dv_m_s, *labels)


def run_planned(item: PlannedExperiment) -> ExperimentRecord:
    """Simulate one planned experiment (a worker's task); a diverged run is returned with its error.

    Parameters
    ----------
    item : PlannedExperiment
        The experiment; one with an ``operating`` condition runs on the linearised model
        (:func:`run_linearised`).
    """
    from hydrosize.simulation import simulate

    if item.operating is not None:
        return run_linearised(item)
    try:
        result = simulate(item.spec)
    except UserError as error:
        empty = np.zeros(0)
        return ExperimentRecord(item.name, empty, empty, empty, item.attached_mass_kg, item.amplitude_v,
                                item.negative_amplitude_v, "model", str(error))
    kept = result.t >= item.skip_s - 1e-12
    return ExperimentRecord(item.name, result.t[kept], result.u[kept], result.v[kept], item.attached_mass_kg,
                            item.amplitude_v, item.negative_amplitude_v, "model")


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


def check_covers_band(record: ExperimentRecord, band_rad_s) -> None:
    """Refuse a record whose sampling cannot carry the fit band.

    Its Nyquist frequency must be at least twice the band's top and it must
    last two periods of the band's bottom. A record whose time column is in
    milliseconds fails the first (a 200 Hz record then looks sampled every
    5 s), and the message says so.

    Parameters
    ----------
    record : ExperimentRecord
        The measured record (time in s).
    band_rad_s : (float, float)
        The fit band (lower, upper), rad/s.

    Raises
    ------
    UserError
        Naming the record, its sampling and the band.
    """
    import math

    t = np.asarray(record.t_s, dtype=float)
    dt_s = float(np.median(np.diff(t)))
    duration_s = float(t[-1] - t[0])
    low, high = band_rad_s
    nyquist_rad_s = math.pi / dt_s
    if nyquist_rad_s < 2 * high:
        hint = (" Is its time column in milliseconds? identify needs seconds."
                if math.pi / (1e-3 * dt_s) >= 2 * high else "")
        raise UserError(f"{record.source}: sampled every {dt_s:.6g} s, its Nyquist frequency "
                        f"{nyquist_rad_s:.3g} rad/s is below twice the fit band's top ({high:g} rad/s).{hint}")
    if duration_s < 2 * (2 * math.pi / low):
        raise UserError(f"{record.source}: lasts {duration_s:.6g} s, less than two periods of the fit band's "
                        f"bottom ({low:g} rad/s: {4 * math.pi / low:.3g} s)")


def read_measured(measured, base_dir=None) -> list[ExperimentRecord]:
    """Read every record of an ``identify.measured`` section, in file order.

    Parameters
    ----------
    measured : MeasuredSpec
        The ``identify.measured`` section: the files, their column names and HDF5 group.
    base_dir : path-like, optional
        Folder for relative file paths (the spec's folder).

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
    """Write a record as CSV (for exchanging with the rig, and for tests).

    Parameters
    ----------
    path : path-like
        The CSV file written (overwritten if it exists).
    record : ExperimentRecord
        Its time (s), command (V) and velocity (m/s) are the three columns.
    columns : sequence of three str
        Header names of the time, command and velocity columns.
    """
    path = Path(path)
    data = np.column_stack([record.t_s, record.u_v, record.v_m_s])
    np.savetxt(path, data, delimiter=",", header=",".join(columns), comments="", fmt="%.10g")
    return path
