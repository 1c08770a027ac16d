"""The ``calibrate.h5`` layout (``kind="calibration"``).

Root attributes: ``cost`` and ``start_cost`` (half the sum of squared
weighted residuals, -), ``s2``, ``dof``, ``nfev``, ``simulations``,
``wall_time_s``, ``message``, ``improved``, ``model_adequate`` (the model
explains the records: s^2 within its range, no residual with structure),
``incomplete`` (always False: a fit is not resumable) and
``calibrated_spec_yaml`` (the case with the estimates). ``parameters/`` holds per fitted parameter its name, scale,
bounds, start, estimate, standard deviation, 95 % interval, its method (jacobian or
profile), the block-robust ratio and flag, and the
covariance and correlation matrices; ``ties/`` the tied paths and their
targets; ``starts/`` where each start began and ended and its cost;
``records/<i>/`` each record (attributes name, source, load, start
position; the windows left out: ``exclude_s``, the limit cycles found in the
record ``cycles_s`` and in the simulation only ``model_cycles_s``), its time and command, and per channel ``measured/``,
``simulated/``, ``residual/`` (simulated - measured) and ``metrics/``
(NRMSE, TIC, lag-1 autocorrelation of the residual).
"""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts import put_dataset, put_texts, read_spec, text, texts
from hydrosize.calibrate.records import Record
from hydrosize.calibrate.result import CalibrationResult, RecordFit

__all__ = ["CHANNEL_UNITS", "PER_PARAMETER", "fill_calibration", "read_calibration"]

PER_PARAMETER = "per parameter (see names)"
CHANNEL_UNITS = {"x": "m", "v": "m/s", "p_A": "Pa", "p_B": "Pa"}


def fill_calibration(f, result):
    """The whole ``calibrate.h5`` layout of ``result`` (a :class:`~hydrosize.calibrate.CalibrationResult`).

    Parameters
    ----------
    f : h5py.File
        The artefact, open for writing (root attributes, groups and datasets are added to it).
    result : CalibrationResult
        The calibration to write.
    """
    f.attrs.update({
        "cost": result.cost, "start_cost": result.start_cost, "cost_units": "-",
        "cost_definition": "half the sum over records and channels of ((simulated - measured) / noise)^2",
        "s2": result.s2, "dof": result.dof, "nfev": result.nfev, "simulations": result.simulations,
        "wall_time_s": result.wall_time_s, "message": result.message, "improved": bool(result.improved),
        "incomplete": False, "calibrated_spec_yaml": result.calibrated_spec.to_yaml(),
        "model_adequate": bool(result.model_adequate),
    })
    parameters = f.create_group("parameters")
    put_texts(parameters, "names", result.names)
    put_texts(parameters, "scale", result.scales)
    for key in ("lower", "upper", "start", "estimate", "std", "interval_low", "interval_high"):
        put_dataset(parameters, key, np.asarray(getattr(result, key), dtype=float), PER_PARAMETER)
    put_texts(parameters, "flags", result.flags)
    put_texts(parameters, "interval_method", result.interval_method)
    put_dataset(parameters, "robust_ratio", np.asarray(result.robust_ratio, dtype=float), "1",
                description="block-robust over classic standard deviation (the larger is used)")
    put_dataset(parameters, "covariance", result.covariance, "product of the two parameters' units",
                description="s^2 (J^T J)^-1 in the fit space, mapped by the delta method")
    put_dataset(parameters, "correlation", result.correlation, "1")
    ties = f.create_group("ties")
    put_texts(ties, "names", list(result.ties))
    put_texts(ties, "targets", list(result.ties.values()))
    starts = f.create_group("starts")
    put_dataset(starts, "start", result.start_points, PER_PARAMETER)
    put_dataset(starts, "estimate", result.start_estimates, PER_PARAMETER)
    put_dataset(starts, "cost", result.start_costs, "-")
    records = f.create_group("records")
    for index, fit in enumerate(result.records):
        _write_record(records.create_group(str(index)), fit)


def _write_record(group, fit: RecordFit):
    record = fit.record
    group.attrs.update({"name": record.name, "source": record.source, "load_kg": record.load_kg,
                        "initial_position_m": record.initial_position_m,
                        "position_given": bool(record.position_given)})
    put_dataset(group, "exclude_s", np.array(record.exclude_s, dtype=float).reshape(-1, 2), "s",
                description="time windows the section left out of the fit (start, end)")
    put_dataset(group, "cycles_s", np.array(record.cycles_s, dtype=float).reshape(-1, 2), "s",
                description="where the record limit-cycles, found and left out (start, end)")
    put_dataset(group, "model_cycles_s", np.array(record.model_cycles_s, dtype=float).reshape(-1, 2), "s",
                description="where the simulation limit-cycles and the record does not, found and left out")
    put_dataset(group, "t", record.t_s, "s", compress=True, description="from the record's first sample")
    put_dataset(group, "u", record.u_v, "V", compress=True)
    put_texts(group, "channels", record.channels)
    for part in ("measured", "simulated", "residual"):
        sub = group.create_group(part)
        for channel in record.channels:
            data = {"measured": record.measured[channel], "simulated": fit.simulated[channel],
                    "residual": fit.residual(channel)}[part]
            put_dataset(sub, channel, data, CHANNEL_UNITS[channel], compress=True)
    put_dataset(group, "scales", np.array([record.scales[c] for c in record.channels]), "1 per channel unit",
                description="factor of each channel's residual: 1/noise or the weight")
    metrics = group.create_group("metrics")
    values = fit.metrics()
    for key, unit in (("nrmse", "1"), ("tic", "1"), ("lag1", "1")):
        put_dataset(metrics, key, np.array([values[c][key] for c in record.channels]), unit)


def read_calibration(f, spec) -> CalibrationResult:
    """The :class:`~hydrosize.calibrate.CalibrationResult` in the open, checked file ``f``, of ``spec``.

    Parameters
    ----------
    f : h5py.File
        A ``calibration`` artefact, open for reading and checked (kind and schema version).
    spec : CaseSpec
        The resolved case the artefact stores (its ``spec_yaml``), kept as the result's ``spec``.
    """
    p = f["parameters"]
    a = f.attrs
    arrays = {key: np.asarray(p[key]) for key in ("lower", "upper", "start", "estimate", "std", "interval_low",
                                                   "interval_high", "covariance", "correlation")}
    records = [_read_record(f["records"][str(i)]) for i in range(len(f["records"]))]
    return CalibrationResult(
        spec=spec, names=tuple(texts(p["names"])) if p["names"].size else (), scales=tuple(texts(p["scale"])),
        ties=dict(zip(texts(f["ties/names"]), texts(f["ties/targets"]))) if f["ties/names"].size else {},
        start_cost=float(a["start_cost"]), cost=float(a["cost"]), improved=bool(a["improved"]),
        nfev=int(a["nfev"]), simulations=int(a["simulations"]), wall_time_s=float(a["wall_time_s"]),
        message=text(a["message"]), start_points=np.asarray(f["starts/start"]),
        start_estimates=np.asarray(f["starts/estimate"]), start_costs=np.asarray(f["starts/cost"]),
        s2=float(a["s2"]), dof=int(a["dof"]), flags=tuple(texts(p["flags"])), records=records,
        calibrated_spec=read_spec(f, "calibrated_spec_yaml"), interval_method=tuple(texts(p["interval_method"])),
        robust_ratio=np.asarray(p["robust_ratio"]), **arrays)


def _read_record(group) -> RecordFit:
    channels = texts(group["channels"])
    scales = np.asarray(group["scales"])
    record = Record(name=text(group.attrs["name"]), source=text(group.attrs["source"]),
                    load_kg=float(group.attrs["load_kg"]), initial_position_m=float(group.attrs["initial_position_m"]),
                    t_s=np.asarray(group["t"]), u_v=np.asarray(group["u"]),
                    measured={c: np.asarray(group["measured"][c]) for c in channels},
                    scales={c: float(s) for c, s in zip(channels, scales)},
                    position_given=bool(group.attrs["position_given"]),
                    exclude_s=[tuple(map(float, window)) for window in np.asarray(group["exclude_s"])],
                    cycles_s=[tuple(map(float, window)) for window in np.asarray(group["cycles_s"])],
                    model_cycles_s=[tuple(map(float, window)) for window in np.asarray(group["model_cycles_s"])])
    return RecordFit(record=record, simulated={c: np.asarray(group["simulated"][c]) for c in channels})
