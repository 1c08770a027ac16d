"""The ``sim.h5`` layout (``kind="simulation"``): every series at the root with
its units, the jerk's filter settings, ``valves/<name>`` opening areas.
The same series layout is a group of ``optimize.h5`` (baseline, optimised)."""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts import put_dataset
from hydrosize.simulation.result import SERIES_UNITS, VALVE_NAMES, SimulationResult

__all__ = ["fill_simulation", "read_series", "read_simulation", "write_series"]


def write_series(group, result):
    """Every series, the jerk's settings and the valve areas of ``result`` into ``group``.

    Parameters
    ----------
    group : h5py.Group
        Where to write: the root of ``sim.h5``, or a group of ``optimize.h5``;
        open for writing.
    result : SimulationResult
        The run, with its resolved spec (the jerk's settings come from
        ``spec.solver`` and ``spec.metrics``).
    """
    spec = result.spec
    for name, unit in SERIES_UNITS.items():
        put_dataset(group, name, getattr(result, name), unit, compress=True)
    # As sim.metrics.jerk does it: a record of at most 3 (order + 1) samples is not filtered.
    filtered = (spec.metrics.jerk_filter == "butterworth"
                and np.size(result.a) > 3 * (spec.metrics.jerk_filter_order + 1))
    group["jerk"].attrs.update({
        "sample_rate_hz": spec.solver.output_rate_hz, "filter": spec.metrics.jerk_filter if filtered else "none",
        "cutoff_hz": spec.metrics.jerk_cutoff_hz, "filter_order": spec.metrics.jerk_filter_order,
        "method": ("zero-phase Butterworth on a(t), then central differences" if filtered
                   else "central differences of a(t), unfiltered")})
    valves = group.create_group("valves")
    valves.attrs["description"] = "opening area of each valve"
    for name, area in result.valves.items():
        put_dataset(valves, name, area, "m^2", compress=True)
    group.attrs["rms_jerk"] = result.rms_jerk
    group.attrs["rms_jerk_units"] = "m/s^3"
    group.attrs["configuration"] = result.configuration
    group.attrs["wall_time_s"] = result.wall_time_s


def read_series(group) -> dict:
    """The fields of a :class:`~hydrosize.simulation.SimulationResult` (all but
    its spec) from a group written by :func:`write_series`.

    Parameters
    ----------
    group : h5py.Group
        A group as :func:`write_series` wrote it, open for reading.

    Raises
    ------
    ValueError
        A series not one number per sample of ``t`` (a damaged file; the result's
        reader makes it one message naming the file).
    """
    series = {name: np.asarray(group[name]) for name in SERIES_UNITS}
    configuration = int(group.attrs["configuration"])
    valves = {name: np.asarray(group["valves"][name]) for name in VALVE_NAMES[configuration]}
    samples = series["t"].shape
    for name, values in [*series.items(), *((f"valves/{v}", a) for v, a in valves.items())]:
        if values.ndim != 1 or values.shape != samples or values.dtype.kind not in "fiu":
            # A reader that took it would compute on garbage: the file is damaged.
            raise ValueError(f"{group.name.rstrip('/')}/{name} has shape {values.shape} and dtype {values.dtype}; "
                             f"every series is one number per sample of t {samples}")
    return dict(series, valves=valves, configuration=configuration,
                rms_jerk=float(group.attrs["rms_jerk"]), wall_time_s=float(group.attrs["wall_time_s"]))


def fill_simulation(f, result):
    """The whole ``sim.h5`` layout.

    Parameters
    ----------
    f : h5py.File
        The artefact open for writing, its provenance attributes already set.
    result : SimulationResult
        The run, with its resolved spec (the solver's method, tolerance,
        step and output rate are written as root attributes).
    """
    spec = result.spec
    f.attrs["solver_method"] = spec.method
    if spec.rtol is not None:
        f.attrs["solver_rtol"] = spec.rtol
    f.attrs["step_s"] = spec.step_s
    f.attrs["output_rate_hz"] = spec.solver.output_rate_hz
    write_series(f, result)


def read_simulation(f, spec) -> SimulationResult:
    """The run a ``sim.h5`` holds.

    Parameters
    ----------
    f : h5py.File
        The open, checked artefact.
    spec : CaseSpec
        Its resolved spec.

    Returns
    -------
    SimulationResult
    """
    return SimulationResult(**read_series(f), spec=spec)
