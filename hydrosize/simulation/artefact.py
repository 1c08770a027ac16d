"""The ``sim.h5`` layout (``kind="simulation"``): every series at the root with
its units, the jerk's filter settings, ``valves/<name>`` opening areas.
The same series layout is a group of ``optimize.h5`` (baseline, optimised)."""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts import put_dataset
from hydrosize.simulation.result import SERIES_UNITS, SimulationResult


def write_series(group, result: SimulationResult):
    """Every series, the jerk's settings and the valve areas of ``result`` into ``group``."""
    spec = result.spec
    for name, unit in SERIES_UNITS.items():
        put_dataset(group, name, getattr(result, name), unit, compress=True)
    group["jerk"].attrs.update({
        "sample_rate_hz": spec.solver.output_rate_hz, "filter": spec.metrics.jerk_filter,
        "cutoff_hz": spec.metrics.jerk_cutoff_hz, "filter_order": spec.metrics.jerk_filter_order,
        "method": "zero-phase Butterworth on a(t), then central differences"})
    valves = group.create_group("valves")
    valves.attrs["description"] = "opening area of each valve"
    for name, area in result.valves.items():
        put_dataset(valves, name, area, "m^2", compress=True)
    group.attrs["rms_jerk"] = result.rms_jerk
    group.attrs["rms_jerk_units"] = "m/s^3"
    group.attrs["configuration"] = result.configuration
    group.attrs["wall_time_s"] = result.wall_time_s


def read_series(group, spec) -> SimulationResult:
    """A :class:`SimulationResult` from a group written by :func:`write_series`."""
    series = {name: np.asarray(group[name]) for name in SERIES_UNITS}
    valves = {name: np.asarray(data) for name, data in group["valves"].items()}
    return SimulationResult(**series, valves=valves, configuration=int(group.attrs["configuration"]),
                            rms_jerk=float(group.attrs["rms_jerk"]), wall_time_s=float(group.attrs["wall_time_s"]),
                            spec=spec)


def fill_simulation(f, result: SimulationResult):
    """The whole ``sim.h5`` layout."""
    spec = result.spec
    f.attrs["solver_method"] = spec.method
    if spec.rtol is not None:
        f.attrs["solver_rtol"] = spec.rtol
    f.attrs["step_s"] = spec.step_s
    f.attrs["output_rate_hz"] = spec.solver.output_rate_hz
    write_series(f, result)


def read_simulation_group(f, spec) -> SimulationResult:
    """Read ``sim.h5`` (opened and checked) back."""
    return read_series(f, spec)
