"""``identify``: experiments -> frequency responses -> fits -> checks -> family.

>>> from hydrosize import load_case
>>> from hydrosize.identify.pipeline import identify
>>> result = identify(load_case("configs/pocv_high_load.yaml"))   # doctest: +SKIP
>>> result.family.transfer_functions()                             # doctest: +SKIP
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from hydrosize.errors import UserError
from hydrosize.identify.experiments import ExperimentRecord, plan, read_measured, run_planned
from hydrosize.identify.family import build_family
from hydrosize.lti import PlantFamily
from hydrosize.identify.fit import TimeDomainCheck, TransferFunctionFit, fit_transfer_function, time_domain_check
from hydrosize.identify.frf import FrequencyResponse, estimate_frf, log_grid


@dataclass
class CaseIdentification:
    """One case: its record, frequency response, fit, time-domain check and flags."""

    record: ExperimentRecord
    frf: Optional[FrequencyResponse] = None
    fit: Optional[TransferFunctionFit] = None
    check: Optional[TimeDomainCheck] = None
    flags: list = field(default_factory=list)

    @property
    def name(self) -> str:
        """The case name."""
        return self.record.name


@dataclass
class IdentificationResult:
    """Every case and the family built from them."""

    cases: list
    family: PlantFamily
    source: str = "model"
    wall_time_s: float = float("nan")


def case_flags(fit: TransferFunctionFit, check: TimeDomainCheck, settings) -> list[str]:
    """Why a case's fit should not be trusted, as readable reasons (empty: none).

    Parameters
    ----------
    fit : TransferFunctionFit
    check : TimeDomainCheck
    settings : IdentifySpec
        Thresholds ``min_band_points``, ``max_cost``, ``max_tic``.

    Returns
    -------
    list of str
    """
    reasons = []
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


def identify_record(record: ExperimentRecord, settings, record_s: Optional[float] = None) -> CaseIdentification:
    """Frequency response, fit, time-domain check and flags of one record.

    Parameters
    ----------
    record : ExperimentRecord
    settings : IdentifySpec
    record_s : float, optional
        Record length for the default window lengths; default the record's.

    Returns
    -------
    CaseIdentification
    """
    if record.error:
        return CaseIdentification(record, flags=[f"experiment failed: {record.error}"])
    omega = log_grid(*settings.grid_rad_s())
    windows = settings.window_lengths_s
    frf = estimate_frf(record.t_s, record.u_v, record.v_m_s, omega, windows, settings.overlap, settings.detrend,
                       source=record.name)
    fit = fit_transfer_function(frf, settings.numerator_order, settings.denominator_order, settings.band_rad_s,
                                settings.coherence_min, settings.fit_delay, settings.max_delay_s,
                                settings.max_cramer_rao_percent, settings.max_insensitivity_percent)
    check = time_domain_check(fit, record.t_s, record.u_v, record.v_m_s)
    return CaseIdentification(record, frf, fit, check, case_flags(fit, check, settings))


def identify_records(records, settings) -> IdentificationResult:
    """Identify given records (measured, or simulated earlier) and build the family.

    Parameters
    ----------
    records : sequence of ExperimentRecord
    settings : IdentifySpec

    Returns
    -------
    IdentificationResult
    """
    started = time.perf_counter()
    cases = [identify_record(r, settings) for r in records]
    family = build_family([c.name for c in cases], [c.fit for c in cases], [c.flags for c in cases],
                          settings.exclude_flagged, settings.numerator_order, settings.denominator_order)
    source = "measured" if records and all(r.source != "model" for r in records) else "model"
    return IdentificationResult(cases, family, source, time.perf_counter() - started)


def identify(case, workers: Optional[int] = None, progress=None) -> IdentificationResult:
    """Run a case spec's identification: the model grid, or its measured records.

    Parameters
    ----------
    case : LoadedCase
        A spec with an ``identify`` section.
    workers : int, optional
        Processes for the experiments (-1: every core); default the spec's.
    progress : callable, optional
        ``progress(done, total, name)`` as experiments finish.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    UserError
        No ``identify`` section, or a measured record that cannot be used.
    """
    started = time.perf_counter()
    spec = case.spec
    settings = spec.identify
    if settings is None:
        raise UserError(f"{case.path or case.name}: no identify section; add one (see docs/identify.md)")
    if settings.measured is not None:
        result = identify_records(read_measured(settings.measured, case.base_dir), settings)
    else:
        result = _identify_on_model(spec, settings.workers if workers is None else workers, progress)
    result.wall_time_s = time.perf_counter() - started
    return result


def _simulate_and_identify(item) -> CaseIdentification:
    """A worker's task: one experiment on the model, identified where it ran."""
    planned, settings = item
    return identify_record(run_planned(planned), settings)


def _identify_on_model(spec, workers, progress) -> IdentificationResult:
    from hydrosize.executors import make_executor

    settings = spec.identify
    planned = plan(spec)
    executor = make_executor(workers)
    cases = []
    try:
        # Batches of one per worker, so that the progress display moves.
        for start in range(0, len(planned), executor.workers):
            batch = planned[start:start + executor.workers]
            cases += executor.map(_simulate_and_identify, [(p, settings) for p in batch])
            if progress is not None:
                progress(len(cases), len(planned), batch[-1].name)
    finally:
        executor.close()
    family = build_family([c.name for c in cases], [c.fit for c in cases], [c.flags for c in cases],
                          settings.exclude_flagged, settings.numerator_order, settings.denominator_order)
    return IdentificationResult(cases, family, "model")
