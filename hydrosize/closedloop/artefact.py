"""The ``closed_loop.h5`` layout (``kind="closed_loop"``).

Root attributes ``sample_rate_hz``, ``wall_time_s`` and ``controller_source``
(``spec`` or the ``qft.h5`` the controller came from). ``controller/`` and
``prefilter/``: the continuous system (attributes ``gain``, ``integrators``;
datasets ``zeros_rad_s``, ``poles_rad_s``, ``complex_zeros``,
``complex_poles``) and the sampled one (dataset ``sos`` with attributes
``sample_time_s``, ``method``, ``prewarp_frequency_rad_s``, NaN for none).
A loop scheduled by direction also has ``retraction_controller/`` and
``retraction_prefilter/``, the pair in force on negative references.
``runs/<load>kg_<±ref>m_s/``: every series with its units, the metrics and
``load_kg``, ``reference_m_s``, ``direction``, ``status``, ``message`` as
attributes, in run order. ``metrics/``: one dataset per metric, one row per run.
"""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts import put_dataset, put_texts, put_transfer_function, read_transfer_function, text
from hydrosize.closedloop.result import ClosedLoopResult, ClosedLoopRun, SampledController

__all__ = ["OPTIONAL_SERIES", "RUN_ATTRS", "RUN_SERIES", "fill_closed_loop", "read_closed_loop", "read_run",
           "write_metrics_table", "write_run"]

RUN_SERIES = {"t": "s", "reference": "m/s", "filtered_reference": "m/s", "v": "m/s", "x": "m", "error": "m/s",
              "command": "V", "saturated": "1", "p_A": "Pa", "p_B": "Pa", "jerk": "m/s^3",
              "lower": "m/s", "upper": "m/s"}
OPTIONAL_SERIES = ("lower", "upper")
# Run attributes that are not metrics.
RUN_ATTRS = ("load_kg", "reference_m_s", "direction", "status", "message")


def write_run(group, run: ClosedLoopRun):
    """One run's attributes, metrics and series into ``group``.

    Parameters
    ----------
    group : h5py.Group
        The run's group (``runs/<name>``), open for writing.
    run : ClosedLoopRun
        The run; series that are None (``lower``, ``upper`` without tracking
        bounds) are left out.
    """
    group.attrs.update({"load_kg": run.load_kg, "reference_m_s": run.reference_step_m_s,
                        "direction": run.direction, "status": run.status, "message": run.message})
    group.attrs.update(run.metrics)
    for name, unit in RUN_SERIES.items():
        data = getattr(run, name)
        if data is not None:
            put_dataset(group, name, data, unit, compress=True)


def _metric(value):
    return bool(value) if isinstance(value, np.bool_) else float(value)


def read_run(group, tracked: bool = False) -> ClosedLoopRun:
    """The :class:`ClosedLoopRun` a group written by :func:`write_run` holds.

    Parameters
    ----------
    group : h5py.Group
        A run's group as :func:`write_run` wrote it, open for reading.
    tracked : bool
        The loop had tracking bounds, so the run must hold ``lower`` and ``upper``
        (``OPTIONAL_SERIES``); without them they are read if there.
    """
    required = RUN_SERIES if tracked else [name for name in RUN_SERIES if name not in OPTIONAL_SERIES]
    series = {name: np.asarray(group[name]) if name in group or name in required else None for name in RUN_SERIES}
    metrics = {key: _metric(value) for key, value in group.attrs.items() if key not in RUN_ATTRS}
    return ClosedLoopRun(load_kg=float(group.attrs["load_kg"]), reference_step_m_s=float(group.attrs["reference_m_s"]),
                         **series, metrics=metrics, status=text(group.attrs["status"]),
                         message=text(group.attrs["message"]))


def write_metrics_table(group, table):
    """One dataset per column of :meth:`ClosedLoopResult.table`, one row per run (NaN where a run has none).

    Parameters
    ----------
    group : h5py.Group
        The ``metrics/`` group, open for writing.
    table : list of dict
        The rows of :meth:`ClosedLoopResult.table`, one per run; a column
        whose values are all strings is written as text, any other as floats.
    """
    group.attrs["description"] = "one row per run, in runs/ order"
    for column in sorted({k for row in table for k in row}):
        values = [row.get(column, np.nan) for row in table]
        if all(isinstance(v, str) for v in values):
            put_texts(group, column, values)
        else:  # the column's name carries its unit (rise_time_s, overshoot_pct, ...)
            put_dataset(group, column, np.array([float(v) for v in values]), "as the column's name says")


def fill_closed_loop(f, result: ClosedLoopResult):
    """The whole ``closed_loop.h5`` layout.

    Parameters
    ----------
    f : h5py.File or h5py.Group
        The artefact open for writing (or the group a ``verify`` layout
        writes it into), its provenance attributes already set.
    result : ClosedLoopResult
        The runs and the sampled controller(s) to write.
    """
    sampled = result.sampled
    f.attrs["sample_rate_hz"] = result.sample_rate_hz
    f.attrs["wall_time_s"] = result.wall_time_s
    f.attrs["controller_source"] = sampled.source
    put_transfer_function(f.create_group("controller"), sampled.controller, sampled.controller_discrete)
    put_transfer_function(f.create_group("prefilter"), sampled.prefilter, sampled.prefilter_discrete)
    if result.retraction is not None:
        f.attrs["retraction_source"] = result.retraction.source
        put_transfer_function(f.create_group("retraction_controller"), result.retraction.controller,
                              result.retraction.controller_discrete)
        put_transfer_function(f.create_group("retraction_prefilter"), result.retraction.prefilter,
                              result.retraction.prefilter_discrete)
    # Groups list alphabetically unless told otherwise: keep the runs in run order.
    runs = f.create_group("runs", track_order=True)
    for run in result.runs:
        write_run(runs.create_group(run.name), run)
    write_metrics_table(f.create_group("metrics"), result.table())


def read_closed_loop(f, spec) -> ClosedLoopResult:
    """Read ``closed_loop.h5`` (opened and checked) back.

    Parameters
    ----------
    f : h5py.File or h5py.Group
        A ``closed_loop`` artefact (or a ``verify`` one, which holds the same
        layout), open for reading and checked (kind and schema version).
    spec : CaseSpec
        The resolved case the artefact stores (its ``spec_yaml``), kept as the result's ``spec``.
    """
    controller, controller_discrete = read_transfer_function(f["controller"])
    prefilter, prefilter_discrete = read_transfer_function(f["prefilter"])
    sampled = SampledController(controller, prefilter, controller_discrete, prefilter_discrete,
                                text(f.attrs["controller_source"]))
    retraction = None
    if "retraction_controller" in f:
        controller, controller_discrete = read_transfer_function(f["retraction_controller"])
        prefilter, prefilter_discrete = read_transfer_function(f["retraction_prefilter"])
        retraction = SampledController(controller, prefilter, controller_discrete, prefilter_discrete,
                                       text(f.attrs["retraction_source"]))
    loop = spec.closed_loop
    tracked = loop is not None and loop.tracking_lower is not None and loop.tracking_upper is not None
    return ClosedLoopResult(runs=[read_run(g, tracked) for g in f["runs"].values()], sampled=sampled,
                            sample_rate_hz=float(f.attrs["sample_rate_hz"]), wall_time_s=float(f.attrs["wall_time_s"]),
                            spec=spec, retraction=retraction)
