"""A QFT design from a case spec's ``qft`` section and its plant families:
templates, bounds, controller, prefilter, analysis and (optionally) the
sampled loop. :func:`hydrosize.qft.run.design_qft` is the stage's entry."""
from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import numpy as np

from hydrosize.errors import UserError
from hydrosize.lti import PlantFamily, Zpk, discretise
from hydrosize.qft.analysis import analyse
from hydrosize.qft.bounds import compute_bounds
from hydrosize.qft.discretise import analyse_sampled
from hydrosize.qft.family import family_from_frd, family_from_list
from hydrosize.qft.loopshaping import ControllerStructure, Sampling, auto_design, bound_margins_db, search_tracking_points
from hydrosize.qft.prefilter import design_prefilter, prefilter_window
from hydrosize.qft.requirements import KINDS, Requirement, Tracking, Weight
from hydrosize.qft.result import QftResult, SearchSummary
from hydrosize.qft.templates import compute_template, default_design_frequencies
from hydrosize.specs.qft import (GivenControllerSpec, IntervalFamilySpec, ListFamilySpec, MagnitudeSpec,
                                 ParametricFamilySpec, QftSpec)

__all__ = ["analysis_grid", "build_box", "build_families", "build_requirements", "default_integrators",
           "design_and_analyse", "design_frequencies"]


def build_box(qft: QftSpec, family_path=None):
    """The parameter box of an interval or parametric ``family`` (None for a list, an frd
    family or an identified one: their verdicts are on their plants).

    Parameters
    ----------
    qft : QftSpec
        The case's ``qft`` section.
    family_path : path-like or IdentificationResult, optional
        An identification whose family replaces the section's (as in :func:`build_families`):
        given, there is no box.
    """
    if family_path is not None or qft.family_from is not None:
        return None
    if isinstance(qft.family, (IntervalFamilySpec, ParametricFamilySpec)):
        return qft.family.uncertain_plant()
    return None


def build_families(qft: QftSpec, base_dir: Path, family_path=None) -> tuple[PlantFamily, PlantFamily]:
    """The design and analysis plant sets of a ``qft`` section.

    Parameters
    ----------
    qft : QftSpec
    base_dir : Path
        Folder of the spec (``family_from`` is relative to it).
    family_path : path-like or IdentificationResult, optional
        An ``identify.h5`` (or the identification in memory) whose family replaces the
        section's ``family`` and ``family_from`` (the pipeline's own identification).

    Returns
    -------
    (PlantFamily, PlantFamily)
        Design set and (denser, for intervals) analysis set.

    Raises
    ------
    UserError
        The identification artefact cannot be read or holds no unflagged plant.
    """
    if family_path is None and qft.family_from is not None:
        family_path = Path(base_dir) / qft.family_from
    if family_path is not None:
        from hydrosize.identify import read_family

        family = read_family(family_path, skip_flagged=True)  # raises if no unflagged plant is left
        return family, family
    spec = qft.family
    if isinstance(spec, (IntervalFamilySpec, ParametricFamilySpec)):
        box = spec.uncertain_plant()
        return (box.sample(spec.edge_points, spec.grid_points),
                box.sample(spec.analysis_edge_points, spec.analysis_grid_points))
    if isinstance(spec, ListFamilySpec):
        family = family_from_list([p.num for p in spec.plants], [p.den for p in spec.plants], spec.nominal_index)
        return family, family
    response = [10 ** (np.asarray(p.magnitude_db) / 20) * np.exp(1j * np.radians(p.phase_deg)) for p in spec.plants]
    family = family_from_frd(spec.frequency_rad_s, response, spec.nominal_index)
    return family, family


def _weight(m: MagnitudeSpec) -> Weight:
    if m.max is not None:
        return Weight(constant=m.max)
    num, den = m.weight.polynomials()
    return Weight(num=num, den=den)


def build_requirements(qft: QftSpec) -> tuple[list, Optional[Tracking]]:
    """The library's requirements and tracking spec from the ``qft.specs`` section.

    Parameters
    ----------
    qft : QftSpec
        The case's ``qft`` section; its ``specs`` are read.

    Returns
    -------
    requirements : list of Requirement
        One per magnitude spec given, in the order of :data:`~hydrosize.qft.requirements.KINDS`.
    tracking : Tracking or None
        None when the section has no tracking spec.
    """
    reqs = []
    for kind in KINDS:
        m = getattr(qft.specs, kind)
        if m is not None:
            reqs.append(Requirement(kind, _weight(m), m.frequency_min_rad_s, m.frequency_max_rad_s))
    t = qft.specs.tracking
    tracking = None
    if t is not None:
        (ln, ld), (un, ud) = t.lower.polynomials(), t.upper.polynomials()
        tracking = Tracking(ln, ld, un, ud, float(t.band_rad_s[0]), float(t.band_rad_s[1]))
    return reqs, tracking


def _band(qft: QftSpec, family: PlantFamily):
    if qft.specs.tracking is not None:
        return tuple(qft.specs.tracking.band_rad_s)
    if not family.is_rational:
        w = family.frd_frequency_rad_s
        return (float(w[0]), float(w[-1]))
    return (0.37, 7.5)


def design_frequencies(qft: QftSpec, family: PlantFamily) -> np.ndarray:
    """Design frequencies: in-band ones plus the stability-only ones, rad/s.

    Parameters
    ----------
    qft : QftSpec
        The case's ``qft`` section: ``design_frequencies_rad_s`` (default 8 across the band) and
        ``stability_frequencies_rad_s`` (default 24 from twice the band's top up to 1e5 rad/s,
        or to the top of an frd family's grid).
    family : PlantFamily
        The design plant set; without a tracking spec, an frd family's grid sets the band.
    """
    band = _band(qft, family)
    inner = np.asarray(qft.design_frequencies_rad_s or default_design_frequencies(band, 8), dtype=float)
    extra = qft.stability_frequencies_rad_s
    if extra is None:
        top = 1e5 if family.is_rational else float(family.frd_frequency_rad_s[-1])
        extra = np.geomspace(2 * band[1], top, 24) if top > 2 * band[1] else []
    return np.unique(np.concatenate([inner, np.asarray(extra, dtype=float)]))


def analysis_grid(qft: QftSpec, family: PlantFamily) -> np.ndarray:
    """The dense analysis frequencies, rad/s.

    Parameters
    ----------
    qft : QftSpec
        The case's ``qft`` section: its ``analysis`` range and number of points.
    family : PlantFamily
        The analysis plant set; an frd family's grid limits the range.
    """
    band = _band(qft, family)
    low = qft.analysis.frequency_min_rad_s or band[0] / 100
    high = qft.analysis.frequency_max_rad_s or 1e6
    if not family.is_rational:
        low = max(low, float(family.frd_frequency_rad_s[0]))
        high = min(high, float(family.frd_frequency_rad_s[-1]))
    grid = np.geomspace(low, high, qft.analysis.points)
    return np.unique(np.concatenate([grid, np.geomspace(band[0], band[1], 100)]))


def _check(qft: QftSpec, design_family: PlantFamily, design_frequency_rad_s):
    """What the spec's validation cannot see: the family's reach, and a prewarp against the sample rate."""
    try:
        design_family.response(design_frequency_rad_s)
    except ValueError as exc:
        raise UserError(f"qft.family: {exc}") from None
    if not isinstance(qft.controller, GivenControllerSpec) and not design_family.is_rational:
        raise UserError("qft.controller: the automatic search checks nominal stability from poles; "
                        "an frd family needs a given controller")
    d = qft.discretise
    prewarp = None if d is None else d.prewarp_frequency_rad_s
    if prewarp is not None and prewarp >= np.pi / d.sample_time_s:
        raise UserError(f"qft.discretise.prewarp_frequency_rad_s: {prewarp:g} rad/s is not below "
                        f"Nyquist ({np.pi / d.sample_time_s:g} rad/s)")


def default_integrators(qft: QftSpec, family: PlantFamily, box=None) -> int:
    """The controller's integrators when the spec leaves them out: a type-1 loop where
    the tracking bounds ask for zero steady-state error (T_L(0) = T_U(0) = 1), none
    otherwise, less the poles at the origin every plant already has.

    Parameters
    ----------
    qft : QftSpec
        The case's ``qft`` section; its ``controller.integrators``, when given, is returned as it is.
    family : PlantFamily
        The design plant set, whose denominators give the plants' type (when no ``box``).
    box : UncertainPlant, optional
        The parameter box: the plants' type is then that of every vertex.
    """
    if qft.controller.integrators is not None:
        return qft.controller.integrators
    if box is not None:
        _, den = box.coefficients(box.vertices())
    else:
        den = family.den
    plant_type = 0
    for k in range(den.shape[1] - 1, -1, -1):
        if np.all(den[:, k] == 0):
            plant_type += 1
        else:
            break
    wanted = 0
    t = qft.specs.tracking
    if t is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            low, high = (float(m.magnitude(np.array([0.0]))[0]) for m in (t.lower, t.upper))
        if np.isfinite(low) and abs(low - 1) <= 1e-6 and abs(high - 1) <= 1e-6:
            wanted = 1
    return max(wanted - plant_type, 0)


def _refuse_unreachable(requirements, integrators: int):
    """Refuse, before any search, a bound no controller of the structure can meet: with integral
    action every plant's |T(0)| is 1, and a proper loop's |S| tends to 1 at high frequency."""
    from hydrosize.qft.requirements import numerator_of

    for requirement in requirements:
        kind = numerator_of(requirement.kind)
        with np.errstate(divide="ignore", invalid="ignore"):   # a weight with a pole at 0: inf, no bound
            at_zero = float(requirement.weight.magnitude(np.array([0.0]))[0])
            at_top = float(requirement.weight.magnitude(np.array([1e12]))[0])
        if kind == "L" and integrators >= 1 and requirement.frequency_min_rad_s == 0:
            limit, where = at_zero, "0 rad/s"
            why = f"with {integrators} integrator(s) every plant's |T(0)| is 1"
        elif kind == "1" and not np.isfinite(requirement.frequency_max_rad_s):
            limit, where = at_top, "high frequency"
            why = "a proper loop's |S| tends to 1"
        else:
            continue
        if np.isfinite(limit) and limit < 1 - 1e-9:
            raise UserError(f"qft.specs.{requirement.kind}: its bound is {limit:.4g} at {where}, below 1, and {why}: "
                            f"no controller can meet it (searching would fail after minutes); raise the bound "
                            f"to at least 1 there, or limit the spec's frequency range")


def design_and_analyse(spec, design_family: PlantFamily, analysis_family: PlantFamily,
                       progress=None, box=None, workers: int = 1, warm_start=None) -> QftResult:
    """Design (or analyse) a QFT controller and prefilter for the given families.

    Parameters
    ----------
    spec : CaseSpec
        The resolved case spec; its ``qft`` section says what to do.
    design_family, analysis_family : PlantFamily
        The template's plants and the (denser) plants the analysis checks.
    progress : callable, optional
        ``progress(done, total, detail)``: once with ``done == 0`` announcing
        the work, then after each step (controller, bounds, prefilter,
        analysis, sampled analysis).
    box : UncertainPlant, optional
        The parameter box the families were sampled from: the analysis (and the
        automatic design's check) is then the worst case over all of it.
    workers : int
        Processes for the automatic design's starts.
    warm_start : (Zpk, Zpk), optional
        A design for a nearby case, its controller and prefilter: the automatic searches
        start from them (``auto_design``'s and ``design_prefilter``'s ``warm_start``).

    Returns
    -------
    QftResult

    Raises
    ------
    UserError
        An frd family does not cover the frequencies needed, an automatic
        search on an frd family, or a prewarp frequency not below Nyquist.
    """
    qft = spec.qft
    steps = 5 if qft.discretise is not None else 4
    report = progress or (lambda done, total, detail: None)
    start = time.perf_counter()
    requirements, tracking = build_requirements(qft)
    freqs = design_frequencies(qft, design_family)
    grid = analysis_grid(qft, analysis_family)
    given = isinstance(qft.controller, GivenControllerSpec)
    _check(qft, design_family, freqs)
    if not given:  # before any work is announced: a bound the structure cannot meet
        _refuse_unreachable(requirements, default_integrators(qft, design_family, box))
    doing = "analysing the given controller" if given else "designing"
    report(0, steps, f"qft-design: {doing} on {design_family.size} design plants at {freqs.size} frequencies, "
                     f"checked on {analysis_family.size} plants")
    search = None
    if given:
        controller = qft.controller.to_zpk()
    else:
        c = qft.controller
        integrators = default_integrators(qft, design_family, box)
        if c.real_zeros + 2 * c.complex_zero_pairs > integrators + c.real_poles + 2 * c.complex_pole_pairs:
            raise UserError(f"qft.controller: {c.real_zeros + 2 * c.complex_zero_pairs} zeros but "
                            f"{integrators + c.real_poles + 2 * c.complex_pole_pairs} poles with {integrators} "
                            f"integrators (the plant's type and the tracking spec's): give more poles")
        structure = ControllerStructure(integrators, c.real_zeros, c.real_poles, c.complex_zero_pairs,
                                        c.complex_pole_pairs)
        # A Tustin controller: the search shapes the sampled loop itself (warped C, the hold).
        d = qft.discretise
        sampling = (Sampling(d.sample_time_s, d.prewarp_frequency_rad_s)
                    if d is not None and d.method == "tustin" else None)
        auto = auto_design(design_family, freqs, requirements, tracking, structure, check_family=analysis_family,
                           check_frequency_rad_s=grid, corner_range_rad_s=c.corner_range_rad_s,
                           margin_db=c.margin_db, tracking_slack_fraction=c.tracking_slack_fraction,
                           max_rounds=c.max_rounds, seed=c.seed, maxiter=c.generations,
                           restarts=c.restarts, box=box, sampling=sampling, noise_band_rad_s=qft.noise_band_rad_s,
                           cost=c.cost, warm_start=None if warm_start is None else warm_start[0],
                           workers=workers)
        controller = auto.controller
        freqs = auto.design_frequency_rad_s
        search = SearchSummary(auto.rounds, auto.converged, auto.wall_time_s, auto.added_plants,
                               tuple(auto.starts))
    report(1, steps, "controller")
    template = compute_template(design_family, freqs)
    phase = np.arange(-360.0, 1e-9, qft.phase_step_deg)
    # The search's tracking pairs (the template's outer hulls): over every pair of a large
    # template the phase grid's bounds took longer than the controller's search.
    bounds = compute_bounds(template, requirements, tracking, phase_deg=phase, tracking_slack_fraction=0.0,
                            tracking_index=search_tracking_points(template))
    margins = bound_margins_db(controller, template, requirements, tracking)
    report(2, steps, "bounds")
    if isinstance(qft.prefilter, GivenControllerSpec):
        prefilter = qft.prefilter.to_zpk()
    elif tracking is None:
        prefilter = Zpk(1.0)
    else:
        band = grid[tracking.applies(grid)]
        if box is not None:
            # The window from the largest and smallest |T| over the whole box (phase plays no part).
            from hydrosize.qft.certify import BoxEvaluator

            ext = BoxEvaluator(box).extremes("tracking", band, controller.response(band))
            closed = 10 ** (np.vstack([ext.high_db, ext.low_db]) / 20)
        else:
            loops = controller.response(band)[None, :] * analysis_family.response(band)
            closed = loops / (1 + loops)
        window = prefilter_window(tracking, band, closed)
        p = qft.prefilter
        dc_gain = None
        if p.match_dc_gain and controller.integrators >= 1:
            # With integral action every plant's T(0) is 1, so F(0) is the steady-state ratio: hold it
            # at the bounds' DC gain where they share one.
            with np.errstate(divide="ignore", invalid="ignore"):
                low, high = (float(g(np.array([0.0]))[0]) for g in (tracking.lower, tracking.upper))
            if np.isfinite(low) and low > 0 and abs(high - low) <= 1e-6 * low:
                dc_gain = low
        prefilter = design_prefilter(window, p.real_zeros, p.real_poles, p.corner_range_rad_s, dc_gain=dc_gain,
                                     warm_start=None if warm_start is None else warm_start[1]).prefilter
    report(3, steps, "prefilter")
    time_s = np.linspace(0.0, qft.analysis.step_duration_s, qft.analysis.step_points)
    analysis = analyse(controller, prefilter, analysis_family, requirements, tracking, grid, time_s, box=box,
                       noise_band_rad_s=qft.noise_band_rad_s)
    report(4, steps, "analysis")
    c_d = f_d = sampled = None
    if qft.discretise is not None:
        d = qft.discretise
        prewarp = d.prewarp_frequency_rad_s
        if d.method == "tustin" and prewarp is None and given:
            # The loop matters most at crossover; below Nyquist with room to spare.
            crossover = analysis.metrics.crossover_rad_s
            prewarp = float(min(crossover, 0.5 * np.pi / d.sample_time_s)) if np.isfinite(crossover) else None
        c_d = discretise(controller, d.sample_time_s, d.method, prewarp)
        f_d = discretise(prefilter, d.sample_time_s, d.method, prewarp)
        sampled = analyse_sampled(c_d, f_d, analysis_family, requirements, tracking, grid, analysis.rows, box=box,
                                  noise_band_rad_s=qft.noise_band_rad_s)
        report(5, steps, "sampled analysis")
    return QftResult(spec, analysis_family, requirements, tracking, template, bounds, controller, prefilter,
                     search, margins, analysis, c_d, f_d, sampled, time.perf_counter() - start)
