"""Run a case's ``calibrate`` section (:func:`calibrate_model`) and hand the calibrated
circuit to other stages (:func:`with_calibrated_circuit`).

>>> from hydrosize.specs import load_case
>>> from hydrosize.calibrate import calibrate_model
>>> result = calibrate_model(load_case("rig.yaml"))     # doctest: +SKIP
>>> result.estimates                               # doctest: +SKIP
"""
from __future__ import annotations

import time
from typing import Optional

import numpy as np

from hydrosize.calibrate.cycles import find_model_cycles, find_record_cycles
from hydrosize.calibrate.fit import (IMPROVEMENT, STATISTICS_STEP, FitSpace, best_of_starts, central_jacobian,
                                     distinct_starts, flags, least_squares_from, profile_intervals, sobol_points, statistics)
from hydrosize.calibrate.model import RecordModel
from hydrosize.calibrate.records import read_records
from hydrosize.calibrate.result import CalibrationResult, RecordFit
from hydrosize.errors import UserError
from hydrosize.executors import make_executor
from hydrosize.specs import CaseSpec, LoadedCase, as_loaded_case
from hydrosize.specs.params import value_at, with_values

__all__ = ["BLOCK_S", "GLOBAL_POINTS_PER_PARAMETER", "MODEL_CYCLE_ROUNDS", "calibrate_model", "with_calibrated_circuit"]

#: Residuals within this long of a record form one block of the block-robust covariance, s: a valve's
#: switching shows in every channel at once and for some tenths of a second.
BLOCK_S = 1.0
#: Points of the global first pass per fitted parameter, by default.
GLOBAL_POINTS_PER_PARAMETER = 8
#: Refits after limit cycles of the model at the estimate are left out (each may find more).
MODEL_CYCLE_ROUNDS = 2


def calibrate_model(case, *, workers: Optional[int] = None, progress=None, inputs=None) -> CalibrationResult:
    """Fit the circuit's parameters named in ``calibrate`` to the rig records.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        A case with a ``calibrate`` section (a :class:`LoadedCase` also gives
        the folder that relative record paths are taken from).
    workers : int, optional
        Processes simulating the records (-1: every core); default the
        section's ``workers``. The result does not depend on it.
    progress : callable, optional
        ``progress(done, total, detail)``: first ``(0, total, announcement)``
        once the start is evaluated, then after each residual evaluation
        (``done`` evaluations of ``total = starts * max_nfev``, the best cost).
    inputs : dict, optional
        Upstream artefacts by stage name; calibrate has no upstream stage.

    Returns
    -------
    CalibrationResult
        With ``improved`` False (and a failure line) when no start did better
        than the case's own values.

    Raises
    ------
    SpecError
        The case has no ``calibrate`` section.
    UserError
        A record that cannot be read or used, or a start whose simulation diverges.
    """
    case = as_loaded_case(case)
    settings = case.section("calibrate", "calibrate", "docs/calibrate.md")
    spec = case.spec
    fitted = settings.free_parameters(spec)
    free = [p for p in fitted if p.tie is None]
    name_of = {p.path: p.name for p in free}
    ties = {p.name: name_of[p.tie] for p in fitted if p.tie is not None}
    names = tuple(p.name for p in free)
    space = FitSpace(names, np.array([p.lower for p in free]), np.array([p.upper for p in free]),
                     np.array([p.log for p in free]))
    records = read_records(settings, case.base_dir, spec.initial.position_m)
    start = np.array([float(value_at(spec, p.path)) for p in free])
    floors = find_record_cycles(records, settings.bandwidth_hz) if settings.detect_cycles else []
    executor = make_executor(settings.workers if workers is None else workers)
    started = time.perf_counter()
    try:
        model = RecordModel(spec, records, space, ties, executor, settings.bandwidth_hz,
                            [not record.position_given for record in records])
        z_start = space.to_unit(start)
        first = model.simulate_many([z_start])[0]
        diverged = [item for item in first if isinstance(item, str)]
        if diverged:
            raise UserError(f"calibrate: the case's own circuit (the fit's start) diverges on a record: "
                            f"{diverged[0]}")
        r_start = model.residuals_of(first)
        total = settings.starts * settings.max_nfev
        if progress is not None:
            found = sum(len(record.cycles_s) for record in records)
            progress(0, total, f"calibrating {len(names)} parameters on {len(records)} records ({model.size} "
                               f"residuals) from a start cost of {0.5 * float(r_start @ r_start):.5g}"
                               + (f"; {found} limit-cycle windows found in the records, left out" if found else ""))
        n_global = GLOBAL_POINTS_PER_PARAMETER * len(names) if settings.global_points is None else settings.global_points
        points = sobol_points(max(n_global, settings.starts - 1), len(names), settings.seed)
        if n_global and settings.starts > 1:    # the global first pass: every point's cost in one batch
            costs = 0.5 * np.sum(model.residuals_many(points) ** 2, axis=1)
            points = points[np.argsort(costs, kind="stable")]
        starts = distinct_starts(z_start, points, settings.starts)
        fun, jac, counter = _objective(model, progress, total)
        best, runs = best_of_starts(fun, jac, starts, settings.max_nfev)
        z, message = np.asarray(best.x), str(best.message)
        outputs = model.simulate_many([z])[0]
        # Where the model limit-cycles at the estimate and the records do not: left out, and fitted again.
        for _ in range(MODEL_CYCLE_ROUNDS if settings.detect_cycles else 0):
            if not find_model_cycles(records, outputs, floors, settings.bandwidth_hz):
                break
            model.refresh()
            again = least_squares_from(fun, jac, z, settings.max_nfev)
            z, message = np.asarray(again.x), str(again.message)
            outputs = model.simulate_many([z])[0]
        r = model.residuals_of(outputs)
        J = central_jacobian(model.residuals_many, z, STATISTICS_STEP)
        cost = 0.5 * float(r @ r)
        stats = statistics(J, r, z, space, nuisance=model.offsets, blocks=model.blocks(BLOCK_S))
        profile = profile_intervals(lambda pts: 0.5 * np.sum(model.residuals_many(pts) ** 2, axis=1), z, cost,
                                    stats, space)
        r_start = model.residuals_of(first)   # on the windows finally left out, so the two costs compare
        start_cost = 0.5 * float(r_start @ r_start)
    finally:
        executor.close()
    wall = time.perf_counter() - started
    stats.interval_low, stats.interval_high = profile.interval_low, profile.interval_high
    has_pressure = any(channel in record.measured for record in records for channel in ("p_A", "p_B"))
    reasons = flags(space, z, stats, settings.max_relative_interval, settings.max_correlation, has_pressure,
                    len({record.load_kg for record in records}))
    estimate = space.from_unit(z)
    calibrated = _calibrated_spec(spec, model.values_with_ties(estimate), case.name)
    fits = [RecordFit(record=record, simulated=output) for record, output in zip(records, outputs)]
    return CalibrationResult(
        spec=spec, names=names, scales=tuple("log" if log else "linear" for log in space.log),
        lower=space.lower, upper=space.upper, ties=ties, start=start, estimate=estimate,
        start_cost=start_cost, cost=cost, improved=bool(cost < start_cost * (1 - IMPROVEMENT)),
        nfev=counter["nfev"], simulations=model.simulations, wall_time_s=wall, message=message,
        start_points=space.from_unit(starts), start_estimates=np.array([space.from_unit(run.x) for run in runs]),
        start_costs=np.array([run.cost for run in runs]), s2=stats.s2, dof=stats.dof, std=stats.std,
        interval_low=stats.interval_low, interval_high=stats.interval_high, covariance=stats.covariance,
        correlation=stats.correlation, flags=tuple(reasons), records=fits, calibrated_spec=calibrated,
        interval_method=profile.method, robust_ratio=stats.robust_ratio)


def _objective(model: RecordModel, progress, total: int):
    """``fun(z)``, ``jac(z)`` for least_squares and the evaluation count."""
    counter = {"nfev": 0, "best": np.inf}

    def fun(z):
        r = model.residuals_many([z])[0]
        counter["nfev"] += 1
        counter["best"] = min(counter["best"], 0.5 * float(r @ r))
        if progress is not None:
            progress(counter["nfev"], total, f"cost {counter['best']:.5g}")
        return r

    def jac(z):
        return central_jacobian(model.residuals_many, z)

    return fun, jac, counter


def _calibrated_spec(spec: CaseSpec, values: dict, name: str) -> CaseSpec:
    """The case with the estimates (and ties) set, named ``<case>_calibrated``."""
    from hydrosize.specs.params import full_path

    values = {full_path(path, spec): value for path, value in values.items()}
    return with_values(spec.model_copy(update={"name": f"{name}_calibrated"}), values, whole=True)


def with_calibrated_circuit(case, calibrate_h5) -> LoadedCase:
    """The case with the circuit a calibration estimated.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        The case; its other sections are kept.
    calibrate_h5 : path-like or CalibrationResult
        A ``calibrate.h5`` whose fit improved on its start and whose model fits its records, or the
        fit in memory (a chain's).

    Returns
    -------
    LoadedCase
        The same ``path`` as ``case`` (relative paths resolve as before).

    Raises
    ------
    UserError
        No such artefact, another kind, a fit that did not improve on its
        start or whose model does not fit its records, or a circuit the rest
        of the case does not validate with.
    """
    case = as_loaded_case(case)
    if isinstance(calibrate_h5, CalibrationResult):
        source, fit = f"the calibration of {calibrate_h5.spec.name or 'the case'}", calibrate_h5
    else:   # read whole, so a damaged artefact is refused, not used for the one spec it holds
        source, fit = str(calibrate_h5), CalibrationResult.read(calibrate_h5)
    improved, calibrated = fit.improved, fit.calibrated_spec
    if not improved:
        raise UserError(f"{source}: the fit it holds did not improve on its start; its circuit is no calibration")
    if not fit.model_adequate:
        raise UserError(f"{source}: the model does not fit its records ({'; '.join(fit.verdict.lines())}); its "
                        f"circuit is no calibration")
    if calibrated.circuit.configuration != case.spec.circuit.configuration:
        raise UserError(f"{source}: it calibrated a configuration {calibrated.circuit.configuration} circuit, and "
                        f"{case.path or case.name} is configuration {case.spec.circuit.configuration}; give the "
                        f"calibrate.h5 of this circuit")
    return case.with_model_of(calibrated, calibrated.calibrate.parameters,
                              f"{case.path or case.name} with the calibrated circuit of {source}")
