"""``identify``: experiments -> frequency responses -> fits -> checks -> family.

One 20 s chirp at 0 kg on configuration 1 (the thesis's grid is 13 of 70 s):

>>> from hydrosize import load_case
>>> from hydrosize.identify import identify_plants
>>> from hydrosize.specs import IdentifySpec
>>> case = load_case("configs/pocv_high_load.yaml")
>>> case.spec.identify = IdentifySpec(loads_kg=[0], amplitudes_v=[2.68], asymmetric=None, workers=1,
...                                   chirp={"duration_s": 20, "omega_min_rad_s": 1.0})
>>> result = identify_plants(case)
>>> [c.name for c in result.cases], result.family.size
(['m0kg_u2.68V'], 1)
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import numpy as np

from hydrosize.identify.experiments import ExperimentRecord, check_covers_band, plan, read_measured, run_planned
from hydrosize.identify.family import build_family
from hydrosize.identify.fit import TimeDomainCheck, TransferFunctionFit, excited, identify_response
from hydrosize.identify.frf import log_grid
from hydrosize.identify.result import CaseIdentification, IdentificationResult
from hydrosize.specs import as_loaded_case

__all__ = ["MIN_EXCITED_SHARE", "case_flags", "identify_plants", "identify_record", "identify_records"]


# A case whose input excited less than this share of the band (of its log-spaced grid points,
# so of its decades) is flagged: a family member must stand for the whole band it is used over.
MIN_EXCITED_SHARE = 0.75


def case_flags(fit: TransferFunctionFit, check: TimeDomainCheck, settings, frf=None) -> list[str]:
    """Why a case's fit should not be trusted, as readable reasons (empty: none).

    Parameters
    ----------
    fit : TransferFunctionFit
    check : TimeDomainCheck
    settings : IdentifySpec
        Thresholds ``min_band_points``, ``max_cost``, ``max_tic``, and the band.
    frf : FrequencyResponse, optional
        The estimate: a case whose input excited less than
        :data:`MIN_EXCITED_SHARE` of the band is flagged, naming the band covered.

    Returns
    -------
    list of str
    """
    reasons = []
    if frf is not None:
        w = frf.omega_rad_s
        low, high = settings.band_rad_s
        in_band = (w >= low) & (w <= high)
        hit = in_band & excited(frf, settings.band_rad_s)
        if in_band.any() and hit.sum() < MIN_EXCITED_SHARE * in_band.sum():
            covered = f"{w[hit].min():.3g}-{w[hit].max():.3g} rad/s" if hit.any() else "none"
            reasons.append(f"band not excited: the input covered {covered} of the band {low:g}-{high:g} rad/s "
                           f"(its spectrum is 20 dB below its peak elsewhere); a longer or wider chirp would")
    if fit.n_points < settings.min_band_points:
        reasons.append(f"low coherence: {fit.n_points} points of the band reach gamma^2 >= "
                       f"{settings.coherence_min:g} (need {settings.min_band_points})")
    if not np.isfinite(fit.cost):
        reasons.append(f"no fit: {fit.message}")
        return reasons
    if fit.cost > settings.max_cost:
        reasons.append(f"high cost: J = {fit.cost:.3g} > {settings.max_cost:g}")
    if not np.isfinite(check.tic) or check.tic > settings.max_tic:
        reasons.append(f"poor time-domain match: TIC = {check.tic:.3g} > {settings.max_tic:g}")
    return reasons


def identify_record(record: ExperimentRecord, settings) -> CaseIdentification:
    """Frequency response, fit, time-domain check and flags of one record.

    Parameters
    ----------
    record : ExperimentRecord
    settings : IdentifySpec

    Returns
    -------
    CaseIdentification
        Only the flag where the experiment failed.
    """
    if record.error:
        return CaseIdentification(record, flags=[f"experiment failed: {record.error}"])
    frf, fit, check = identify_response(
        record.t_s, record.u_v, record.v_m_s, log_grid(*settings.grid_rad_s()),
        window_lengths_s=settings.window_lengths_s, overlap=settings.overlap, detrend=settings.detrend,
        numerator_order=settings.numerator_order, denominator_order=settings.denominator_order,
        band_rad_s=settings.band_rad_s, coherence_min=settings.coherence_min, fit_delay=settings.fit_delay,
        max_delay_s=settings.max_delay_s, minimum_phase=settings.minimum_phase,
        max_interval_percent=settings.max_interval_percent, source=record.name)
    return CaseIdentification(record, frf, fit, check, case_flags(fit, check, settings, frf))


def identify_records(records, settings, progress=None) -> IdentificationResult:
    """Identify given records (measured, or simulated earlier) and build the family.

    Parameters
    ----------
    records : sequence of ExperimentRecord
    settings : IdentifySpec
    progress : callable, optional
        ``progress(done, total, case name)`` as records are identified.

    Returns
    -------
    IdentificationResult
        Without a spec (:func:`identify_plants` sets it).
    """
    started = time.perf_counter()
    cases = []
    for record in records:
        cases.append(identify_record(record, settings))
        if progress is not None:
            progress(len(cases), len(records), record.name)
    source = "measured" if records and all(r.source != "model" for r in records) else "model"
    return IdentificationResult(cases, _family(cases, settings), source, time.perf_counter() - started)


def identify_plants(case, *, workers: Optional[int] = None, progress=None, inputs=None) -> IdentificationResult:
    """Run a case's identification: the model grid, or its measured records.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        A spec with an ``identify`` section (a :class:`LoadedCase` also gives
        the folder that relative record paths are taken from; a bare spec
        takes them from the working folder).
    workers : int, optional
        Processes for the model's experiments (-1: every core); default the spec's.
    progress : callable, optional
        ``progress(0, total, what)`` first, then ``progress(done, total, case name)``
        as experiments finish.
    inputs : dict, optional
        ``{"calibrate": path, "optimize": path}``: the circuit of a
        ``calibrate.h5``, then of an ``optimize.h5``, that the experiments run on.

    Returns
    -------
    IdentificationResult
        With ``spec`` the resolved spec that ran (the optimised circuit where given).

    Raises
    ------
    SpecError
        No ``identify`` section.
    UserError
        A measured record that cannot be used, or an optimize artefact that
        cannot be read.
    """
    started = time.perf_counter()
    loaded = as_loaded_case(case)
    loaded.section("identify", "identify", "docs/identify.md")
    title = f"identifying {loaded.name}"
    if inputs:
        from hydrosize.optimize import with_upstream_circuit
        loaded = with_upstream_circuit(loaded, inputs)
        title += "".join(f" on the {kind} circuit of " + (str(inputs[name]) if isinstance(inputs[name], (str, Path))
                                                            else f"this run's {name}")
                         for name, kind in (("calibrate", "calibrated"), ("optimize", "optimised"))
                         if inputs.get(name) is not None)
    spec = loaded.spec
    settings = spec.identify
    if settings.measured is not None:
        records = read_measured(settings.measured, loaded.base_dir)
        for record in records:
            check_covers_band(record, settings.band_rad_s)
        if progress is not None:
            progress(0, len(records), f"identifying {loaded.name}: {len(records)} measured records")
        result = identify_records(records, settings, progress)
    else:
        result = _identify_on_model(spec, settings.workers if workers is None else workers, progress, title)
    result.spec = spec
    result.wall_time_s = time.perf_counter() - started
    return result


def _family(cases, settings):
    return build_family([c.name for c in cases], [c.fit for c in cases], [c.flags for c in cases],
                        settings.exclude_flagged, settings.numerator_order, settings.denominator_order)


def _simulate_and_identify(item) -> CaseIdentification:
    """A worker's task: one experiment on the model, identified where it ran."""
    planned, settings = item
    return identify_record(run_planned(planned), settings)


def _identify_on_model(spec, workers, progress, title) -> IdentificationResult:
    from hydrosize.executors import make_executor

    settings = spec.identify
    planned = plan(spec)
    executor = make_executor(workers)
    cases = []
    try:
        if progress is not None:
            on = "the model linearised about steady motion" if settings.linearised else "the model"
            progress(0, len(planned), f"{title}: {len(planned)} chirp experiments on {on} on "
                                      f"{executor.workers} worker(s)")
        # Batches of one per worker let the progress display move; without one, one batch.
        size = executor.workers if progress is not None else len(planned)
        for start in range(0, len(planned), size):
            batch = planned[start:start + size]
            cases += executor.map(_simulate_and_identify, [(p, settings) for p in batch])
            if progress is not None:
                progress(len(cases), len(planned), batch[-1].name)
    finally:
        executor.close()
    return IdentificationResult(cases, _family(cases, settings), "linearisation" if settings.linearised else "model")
