"""Run a QFT design from a case spec's ``qft`` section: family, templates,
bounds, controller, prefilter, analysis and (optionally) the sampled loop."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from hydrosize.errors import UserError
from hydrosize.qft.analysis import Analysis, analyse
from hydrosize.qft.bounds import BoundSet, DEFAULT_PHASE_DEG, compute_bounds
from hydrosize.qft.discretise import SampledAnalysis, analyse_sampled
from hydrosize.lti import DiscreteFilter, PlantFamily, Zpk, discretise
from hydrosize.qft.family import (IntervalStructure, family_from_frd, family_from_list,
                                  sample_intervals)
from hydrosize.qft.loopshaping import AutoDesign, ControllerStructure, auto_design, bound_margins_db
from hydrosize.qft.prefilter import PrefilterDesign, design_prefilter, prefilter_window
from hydrosize.qft.requirements import Requirement, Tracking, Weight
from hydrosize.specs.qft import (FrdFamilySpec, GivenControllerSpec, IntervalFamilySpec, ListFamilySpec,
                                MagnitudeSpec, QftSpec)
from hydrosize.qft.templates import Template, compute_template, default_design_frequencies


@dataclass
class QftResult:
    """Everything ``qft-design`` computed.

    Attributes
    ----------
    design_family, analysis_family : PlantFamily
    requirements : list of Requirement
    tracking : Tracking or None
    template : Template
        At the final design frequencies.
    bounds : BoundSet
        On the phase grid.
    controller, prefilter : Zpk
    auto : AutoDesign or None
    prefilter_design : PrefilterDesign or None
    bound_margins_db : dict of str -> ndarray
        Each spec's margin from its bound at the design frequencies.
    analysis : Analysis
    controller_discrete, prefilter_discrete : DiscreteFilter or None
    sampled : SampledAnalysis or None
    wall_time_s : float
    """

    design_family: PlantFamily
    analysis_family: PlantFamily
    requirements: list
    tracking: Optional[Tracking]
    template: Template
    bounds: BoundSet
    controller: Zpk
    prefilter: Zpk
    auto: Optional[AutoDesign]
    prefilter_design: Optional[PrefilterDesign]
    bound_margins_db: dict
    analysis: Analysis
    controller_discrete: Optional[DiscreteFilter]
    prefilter_discrete: Optional[DiscreteFilter]
    sampled: Optional[SampledAnalysis]
    wall_time_s: float

    @property
    def controller_tf(self):
        """C(s) as a ``control.TransferFunction``."""
        return self.controller.to_tf()

    @property
    def prefilter_tf(self):
        """F(s) as a ``control.TransferFunction``."""
        return self.prefilter.to_tf()


def _interval(c):
    return (float(c), float(c)) if not isinstance(c, (tuple, list)) else (float(c[0]), float(c[1]))


def build_families(qft: QftSpec, base_dir: Path) -> tuple[PlantFamily, PlantFamily]:
    """The design and analysis plant sets of a ``qft`` section.

    Parameters
    ----------
    qft : QftSpec
    base_dir : Path
        Folder of the spec (``family_from`` is relative to it).

    Returns
    -------
    (PlantFamily, PlantFamily)
        Design set and (denser, for intervals) analysis set.
    """
    if qft.family_from is not None:
        from hydrosize.qft.artefact import read_identified_family

        family = read_identified_family(base_dir / qft.family_from)
        return family, family
    spec = qft.family
    if isinstance(spec, IntervalFamilySpec):
        structure = IntervalStructure([_interval(c) for c in spec.numerator],
                                      [_interval(c) for c in spec.denominator])
        design = sample_intervals(structure, spec.edge_points, spec.grid_points, spec.nominal)
        dense = sample_intervals(structure, spec.analysis_edge_points, spec.analysis_grid_points, spec.nominal)
        return design, dense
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
    """The library's requirements and tracking spec from the ``qft.specs`` section."""
    reqs = []
    for kind in ("robust_stability", "sensitivity", "output_disturbance", "input_disturbance", "effort"):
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
    """Design frequencies: in-band ones plus the stability-only ones, rad/s."""
    band = _band(qft, family)
    inner = np.asarray(qft.design_frequencies_rad_s or default_design_frequencies(band, 8), dtype=float)
    extra = qft.stability_frequencies_rad_s
    if extra is None:
        top = 1e5 if family.is_rational else float(family.frd_frequency_rad_s[-1])
        extra = np.geomspace(2 * band[1], top, 24) if top > 2 * band[1] else []
    return np.unique(np.concatenate([inner, np.asarray(extra, dtype=float)]))


def analysis_grid(qft: QftSpec, family: PlantFamily) -> np.ndarray:
    """The dense analysis frequencies, rad/s."""
    band = _band(qft, family)
    low = qft.analysis.frequency_min_rad_s or band[0] / 100
    high = qft.analysis.frequency_max_rad_s or 1e6
    if not family.is_rational:
        low = max(low, float(family.frd_frequency_rad_s[0]))
        high = min(high, float(family.frd_frequency_rad_s[-1]))
    grid = np.geomspace(low, high, qft.analysis.points)
    return np.unique(np.concatenate([grid, np.geomspace(band[0], band[1], 100)]))


def run_qft(qft: QftSpec, base_dir: Path = Path(".")) -> QftResult:
    """Design (or analyse) a QFT controller and prefilter from a ``qft`` section.

    Parameters
    ----------
    qft : QftSpec
        The validated section.
    base_dir : Path
        The spec's folder, for ``family_from``.

    Returns
    -------
    QftResult

    Raises
    ------
    UserError
        The family file cannot be read, or an FRD family does not cover the frequencies needed.
    """
    start = time.perf_counter()
    design_family, dense_family = build_families(qft, base_dir)
    requirements, tracking = build_requirements(qft)
    freqs = design_frequencies(qft, design_family)
    grid = analysis_grid(qft, dense_family)
    try:
        design_family.response(freqs)
    except ValueError as exc:
        raise UserError(f"qft.family: {exc}") from None
    auto = None
    if isinstance(qft.controller, GivenControllerSpec):
        controller = qft.controller.to_zpk()
    else:
        if not design_family.is_rational:
            raise UserError("qft.controller: the automatic search checks nominal stability from poles; "
                            "an frd family needs a given controller")
        c = qft.controller
        structure = ControllerStructure(c.integrators, c.real_zeros, c.real_poles, c.complex_zero_pairs,
                                        c.complex_pole_pairs)
        auto = auto_design(design_family, freqs, requirements, tracking, structure, check_family=dense_family,
                           check_frequency_rad_s=grid, corner_range_rad_s=c.corner_range_rad_s,
                           margin_db=c.margin_db, tracking_slack_fraction=c.tracking_slack_fraction,
                           max_rounds=c.max_rounds, seed=c.seed, maxiter=c.generations,
                           restarts=c.restarts)
        controller = auto.controller
        freqs = auto.design_frequency_rad_s
    template = compute_template(design_family, freqs)
    phase = np.arange(-360.0, 1e-9, qft.phase_step_deg)
    bounds = compute_bounds(template, requirements, tracking, phase_deg=phase,
                            tracking_slack_fraction=0.0)
    margins = bound_margins_db(controller, template, requirements, tracking)
    prefilter_design = None
    if isinstance(qft.prefilter, GivenControllerSpec):
        prefilter = qft.prefilter.to_zpk()
    elif tracking is None:
        prefilter = Zpk(1.0)
    else:
        band = grid[tracking.applies(grid)]
        loops = controller.response(band)[None, :] * dense_family.response(band)
        window = prefilter_window(tracking, band, loops / (1 + loops))
        p = qft.prefilter
        prefilter_design = design_prefilter(window, p.real_zeros, p.real_poles, p.corner_range_rad_s)
        prefilter = prefilter_design.prefilter
    time_s = np.linspace(0.0, qft.analysis.step_duration_s, qft.analysis.step_points)
    analysis = analyse(controller, prefilter, dense_family, requirements, tracking, grid, time_s)
    c_d = f_d = sampled = None
    if qft.discretise is not None:
        d = qft.discretise
        nyquist = np.pi / d.sample_time_s
        prewarp = d.prewarp_frequency_rad_s
        if d.method == "tustin" and prewarp is None:
            crossover = analysis.metrics.crossover_rad_s
            prewarp = float(min(crossover, 0.5 * nyquist)) if np.isfinite(crossover) else None
        if prewarp is not None and prewarp >= nyquist:
            raise UserError(f"qft.discretise.prewarp_frequency_rad_s: {prewarp:g} rad/s is not below "
                            f"Nyquist ({nyquist:g} rad/s)")
        c_d = discretise(controller, d.sample_time_s, d.method, prewarp)
        f_d = discretise(prefilter, d.sample_time_s, d.method, prewarp)
        sampled = analyse_sampled(c_d, f_d, dense_family, requirements, tracking, grid, analysis.rows)
    return QftResult(design_family, dense_family, requirements, tracking, template, bounds, controller,
                     prefilter, auto, prefilter_design, margins, analysis, c_d, f_d, sampled,
                     time.perf_counter() - start)
