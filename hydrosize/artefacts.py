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
            if spec.rtol is not None:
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


# --------------------------------------------------------------------------- optimization
def write_optimization(path, sized, spec_yaml: str, extra_attrs=None) -> Path:
    """Write a ``kind='optimization'`` artefact atomically and return its path.

    Parameters
    ----------
    path : path-like
        Where to write (``runs/<case>/optimize.h5``).
    sized : hydrosize.optimize.sizing.ValveSizingResult
        The run, complete or interrupted.
    spec_yaml : str
        The resolved case spec as YAML text.
    extra_attrs : dict, optional
        More root attributes (the pipeline's hashes).

    Returns
    -------
    Path
    """
    path = Path(path)
    result, problem = sized.result, sized.problem
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance("optimization", spec_yaml))
            f.attrs.update(extra_attrs or {})
            f.attrs.update({
                "best_objective": result.fun, "baseline_objective": sized.baseline_objective,
                "objective_units": "m/s^3", "objective": "weighted mean RMS jerk over the loads",
                "nfev": result.nfev, "ncalls": result.ncalls, "nit": result.nit,
                "wall_time_s": result.wall_time_s, "method": result.method, "message": result.message,
                "success": bool(result.success), "incomplete": bool(result.incomplete),
            })
            names = np.array(problem.names, dtype=h5py.string_dtype())
            parameters = f.create_group("parameters")
            parameters.create_dataset("names", data=names)
            for key, values in (("best", result.x), ("baseline", sized.baseline_x),
                                ("lower", problem.lower), ("upper", problem.upper)):
                parameters.create_dataset(key, data=values).attrs["units"] = "per parameter (see names)"
            parameters.create_dataset("load_masses_kg", data=problem.masses_kg).attrs["units"] = "kg"
            parameters.create_dataset("load_weights", data=problem.weights).attrs["units"] = "1"
            history = f.create_group("history")
            history.attrs["description"] = "every evaluation in order; run = index into runs/"
            history.create_dataset("x", data=result.history_x, compression="gzip").attrs["units"] = "per parameter"
            history.create_dataset("objective", data=result.history_f, compression="gzip").attrs["units"] = "m/s^3"
            history.create_dataset("run", data=result.history_run, compression="gzip").attrs["units"] = "1"
            runs = f.create_group("runs")
            runs.attrs["description"] = ("stages in order: local Nelder-Mead runs and projection batches (MNM), "
                                         "the swarm and its polish (PSO)")
            runs.create_dataset("kind", data=np.array([r.kind for r in result.runs], dtype=h5py.string_dtype()))
            for key in ("start", "x"):
                data = np.array([getattr(r, key) for r in result.runs]).reshape(len(result.runs), len(problem.names))
                runs.create_dataset(key, data=data).attrs["units"] = "per parameter"
            runs.create_dataset("objective", data=np.array([r.fun for r in result.runs])).attrs["units"] = "m/s^3"
            runs.create_dataset("nfev", data=np.array([r.nfev for r in result.runs], int)).attrs["units"] = "1"
            runs.create_dataset("nit", data=np.array([r.nit for r in result.runs], int)).attrs["units"] = "1"
            runs.create_dataset("first_eval", data=np.array([r.first_eval for r in result.runs], int)).attrs["units"] = "1"
            signal_spec = sized.optimised_spec
            for group_name, simulation in (("baseline", sized.baseline_simulation),
                                           ("optimised", sized.optimised_simulation)):
                if simulation is None:  # it diverged
                    continue
                group = f.create_group(group_name)
                group.attrs["attached_mass_kg"] = float(problem.masses_kg[0])
                group.attrs["rms_jerk"] = simulation.rms_jerk
                group.attrs["configuration"] = simulation.configuration
                _write_series(group, simulation, signal_spec)
    return path


def read_optimization_history(path):
    """The parameter names and the :class:`~hydrosize.optimize.OptimizeResult`
    stored in an optimization artefact (enough to resume it), and its spec hash.

    Returns
    -------
    names : tuple of str
    result : OptimizeResult
    spec_sha256 : str
    """
    from hydrosize.optimize import OptimizeResult, RunRecord

    with open_artefact(path, "optimization") as f:
        names = tuple(n.decode() if isinstance(n, bytes) else str(n) for n in f["parameters/names"][()])
        xs = np.asarray(f["history/x"]).reshape(-1, len(names))
        fs = np.asarray(f["history/objective"])
        run_index = np.asarray(f["history/run"])
        runs = []
        g = f["runs"]
        kinds = [k.decode() if isinstance(k, bytes) else str(k) for k in g["kind"][()]]
        for i, kind in enumerate(kinds):
            first = int(g["first_eval"][i])
            last = int(g["first_eval"][i + 1]) if i + 1 < len(kinds) else fs.size
            runs.append(RunRecord(kind=kind, start=np.asarray(g["start"][i]), x=np.asarray(g["x"][i]),
                                  fun=float(g["objective"][i]), nit=int(g["nit"][i]), first_eval=first,
                                  history=fs[first:last]))
        result = OptimizeResult(
            x=np.asarray(f["parameters/best"]), fun=float(f.attrs["best_objective"]), nfev=int(f.attrs["nfev"]),
            nit=int(f.attrs["nit"]), success=bool(f.attrs["success"]), message=str(f.attrs["message"]),
            method=str(f.attrs["method"]), runs=runs, history_x=xs, history_f=fs, history_run=run_index,
            incomplete=bool(f.attrs["incomplete"]), wall_time_s=float(f.attrs["wall_time_s"]),
            ncalls=int(f.attrs["ncalls"]))
        return names, result, str(f.attrs["spec_sha256"])


# --------------------------------------------------------------------------- operating map
def write_operating_map(path, maps, specs) -> Path:
    """Write a ``kind='operating_map'`` artefact: one group per circuit.

    Parameters
    ----------
    path : path-like
        Where to write.
    maps : list of hydrosize.opmap.OperatingMap
        The maps, one per circuit.
    specs : list of CaseSpec
        The circuits' specs, in the same order.

    Returns
    -------
    Path
    """
    path = Path(path)
    joined = "---\n".join(spec.to_yaml() for spec in specs)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance("operating_map", joined))
            f.attrs["method"] = ("open loop: constant command u = v_ref A / k_pmp from rest (A_a extending, A_b retracting); "
                                 "oscillation = sqrt(2) x RMS of v about a quadratic trend over the holding window")
            for operating_map, spec in zip(maps, specs):
                g = f.create_group(operating_map.name)
                g.attrs["configuration"] = operating_map.configuration
                g.attrs["oscillation_fraction"] = operating_map.oscillation_fraction
                g.attrs["spec_yaml"] = spec.to_yaml()
                for name, unit in (("loads_kg", "kg"), ("velocities_m_s", "m/s"), ("oscillation_m_s", "m/s"),
                                   ("rms_jerk_m_s3", "m/s^3"), ("mean_velocity_m_s", "m/s"),
                                   ("oscillates", "1"), ("failed", "1")):
                    g.create_dataset(name, data=getattr(operating_map, name)).attrs["units"] = unit
    return path


# --------------------------------------------------------------------------- closed loop
_RUN_SERIES = {"t": "s", "reference": "m/s", "filtered_reference": "m/s", "v": "m/s", "x": "m", "error": "m/s",
               "command": "V", "saturated": "1", "p_A": "Pa", "p_B": "Pa", "jerk": "m/s^3",
               "lower": "m/s", "upper": "m/s"}


def write_closed_loop(path, result, spec_yaml: str, extra_attrs=None) -> Path:
    """Write a ``kind='closed_loop'`` artefact atomically.

    Parameters
    ----------
    path : path-like
        Where to write (``runs/<case>/closed_loop.h5``).
    result : hydrosize.closedloop.run.ClosedLoopResult
        The runs.
    spec_yaml : str
        The resolved case spec as YAML text.
    extra_attrs : dict, optional
        More root attributes (the pipeline's hashes).

    Returns
    -------
    Path
    """
    path = Path(path)
    table = result.table()
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance("closed_loop", spec_yaml))
            f.attrs.update(extra_attrs or {})
            f.attrs["sample_rate_hz"] = result.sample_rate_hz
            f.attrs["wall_time_s"] = result.wall_time_s
            for name, system, sos in (("controller", result.controller, result.sos_controller),
                                      ("prefilter", result.prefilter, result.sos_prefilter)):
                g = f.create_group(name)
                g.attrs["gain"] = system.gain
                g.attrs["integrators"] = system.integrators
                g.attrs["form"] = "gain prod(s/z+1) prod(s^2/wn^2+2 zeta s/wn+1) / (s^i prod(s/p+1) ...)"
                for key in ("zeros_rad_s", "poles_rad_s"):
                    g.create_dataset(key, data=np.array(getattr(system, key), float)).attrs["units"] = "rad/s"
                for key in ("complex_zeros", "complex_poles"):
                    data = np.array(getattr(system, key), float).reshape(-1, 2)
                    g.create_dataset(key, data=data).attrs["units"] = "[rad/s, 1]: omega_n, zeta"
                g.create_dataset("sos", data=sos).attrs["units"] = "scipy second-order sections at sample_rate_hz"
            runs = f.create_group("runs")
            for run in result.runs:
                g = runs.create_group(run.name)
                g.attrs.update({"load_kg": run.load_kg, "reference_m_s": run.reference_step_m_s,
                                "direction": run.direction, "status": run.status, "message": run.message})
                g.attrs.update({k: v for k, v in run.metrics.items()})
                for name, unit in _RUN_SERIES.items():
                    data = getattr(run, name)
                    if data is not None:
                        g.create_dataset(name, data=data, compression="gzip", shuffle=True).attrs["units"] = unit
            metrics = f.create_group("metrics")
            metrics.attrs["description"] = "one row per run, in runs/ order"
            columns = sorted({k for row in table for k in row})
            for column in columns:
                values = [row.get(column, np.nan) for row in table]
                if all(isinstance(v, str) for v in values):
                    data = np.array(values, dtype=h5py.string_dtype())
                else:
                    data = np.array([float(v) for v in values])
                metrics.create_dataset(column, data=data)
    return path


# --------------------------------------------------------------------------- identification
def _dataset(group, name, data, units, **attrs):
    dataset = group.create_dataset(name, data=data)
    dataset.attrs["units"] = units
    dataset.attrs.update(attrs)
    return dataset


def _strings(values):
    return np.array([str(v) for v in values], dtype=h5py.string_dtype())


def write_identification(path, result, spec_yaml: str, extra_attrs=None) -> Path:
    """Write a ``kind='identification'`` artefact atomically and return its path.

    Layout: ``cases/<case>/`` (``t``, ``u``, ``v``, ``omega``, complex ``H``,
    ``coherence``, ``random_error``, fitted ``num``, ``den``, ``delay``, ``J``,
    ``tic``, ``v_predicted``, ``coefficients/{names,values,cramer_rao,
    insensitivity,insensitive}``, ``flags``) and ``family/`` (per case
    ``family/<case>/{num,den}``; stacked ``num``, ``den``, ``case_names``;
    ``ranges/<coefficient>`` = [min, max]; ``flagged_cases``, ``excluded_cases``).

    Parameters
    ----------
    path : path-like
        Where to write (``runs/<case>/identify.h5``).
    result : hydrosize.identify.pipeline.IdentificationResult
        The cases and the family.
    spec_yaml : str
        The resolved case spec as YAML text.
    extra_attrs : dict, optional
        More root attributes (the pipeline's hashes).

    Returns
    -------
    Path
    """
    path = Path(path)
    family = result.family
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs.update(provenance("identification", spec_yaml))
            f.attrs.update(extra_attrs or {})
            f.attrs.update({"source": result.source, "wall_time_s": result.wall_time_s,
                            "n_cases": len(result.cases), "model": "(b_m s^m + ... + b_0)/(s^n + ... + a_0) * exp(-s delay)",
                            "H_units": "m/s per V"})
            cases = f.create_group("cases")
            for case in result.cases:
                g = cases.create_group(case.name)
                record = case.record
                g.attrs["source"] = record.source
                for key in ("attached_mass_kg", "amplitude_v", "negative_amplitude_v"):
                    value = getattr(record, key)
                    g.attrs[key] = np.nan if value is None else float(value)
                g.attrs["error"] = record.error
                g.attrs["flagged"] = bool(case.flags)
                g.create_dataset("flags", data=_strings(case.flags))
                for name, data, units in (("t", record.t_s, "s"), ("u", record.u_v, "V"), ("v", record.v_m_s, "m/s")):
                    g.create_dataset(name, data=data, compression="gzip", shuffle=True).attrs["units"] = units
                if case.frf is None:
                    continue
                frf, fit, check = case.frf, case.fit, case.check
                _dataset(g, "omega", frf.omega_rad_s, "rad/s")
                _dataset(g, "H", frf.H, "m/s per V", estimator="H1, composite of windows (docs/identify.md)")
                _dataset(g, "coherence", frf.coherence, "1")
                _dataset(g, "random_error", frf.random_error, "1", formula="sqrt(1-g2)/(|g| sqrt(2 n_d))")
                _dataset(g, "window_lengths", frf.window_lengths_s, "s")
                _dataset(g, "num", fit.num, "per coefficient: m/s/V * s^k", order="highest power first")
                _dataset(g, "den", fit.den, "per coefficient: s^k", order="highest power first")
                _dataset(g, "delay", fit.delay_s, "s")
                _dataset(g, "J", fit.cost, "1", definition="(20/n) sum W_g [dB^2 + 0.01745 deg^2]")
                _dataset(g, "tic", check.tic, "1", definition="rms(y - y_hat)/(rms y + rms y_hat), means removed")
                _dataset(g, "fit_omega", fit.omega_rad_s, "rad/s")
                g.create_dataset("v_predicted", data=check.y_hat + record.v_m_s.mean(), compression="gzip",
                                 shuffle=True).attrs["units"] = "m/s"
                c = g.create_group("coefficients")
                c.create_dataset("names", data=_strings(fit.names))
                _dataset(c, "values", fit.values, "per coefficient (see names)")
                _dataset(c, "cramer_rao", fit.cramer_rao, "per coefficient", definition="sqrt(diag(H^-1)), H = 2 Jr^T Jr")
                _dataset(c, "insensitivity", fit.insensitivity, "per coefficient", definition="1/sqrt(diag(H))")
                _dataset(c, "insensitive", fit.insensitive.astype(np.int8), "1", meaning="1: not determined by the band")
            fam = f.create_group("family")
            fam.attrs["description"] = ("the discrete set of fitted plants (m/s per V), highest power first; "
                                        "ranges as Tables 6.1/6.2")
            fam.create_dataset("case_names", data=_strings(family.case_names))
            _dataset(fam, "num", family.num, "m/s/V * s^k")
            _dataset(fam, "den", family.den, "s^k")
            for name, num, den in zip(family.case_names, family.num, family.den):
                member = fam.create_group(name)
                _dataset(member, "num", num, "m/s/V * s^k")
                _dataset(member, "den", den, "s^k")
            ranges = fam.create_group("ranges")
            for name, (low, high) in family.ranges.items():
                _dataset(ranges, name, np.array([low, high]), "per coefficient", meaning="[min, max]")
            fam.create_dataset("flagged_cases", data=_strings(family.flagged))
            fam.create_dataset("excluded_cases", data=_strings(family.excluded))
    return path


def read_family(path):
    """The plant family of an identification artefact as a list of
    :class:`control.TransferFunction`, and their case names.

    Returns
    -------
    plants : list of control.TransferFunction
    case_names : list of str
    """
    import control

    with open_artefact(path, "identification") as f:
        num, den = np.asarray(f["family/num"]), np.asarray(f["family/den"])
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["family/case_names"][()]]
    return [control.tf(n, d) for n, d in zip(num, den)], names
