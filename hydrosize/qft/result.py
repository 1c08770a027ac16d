"""The result of ``qft-design``: the controller and prefilter, the templates and
bounds they were shaped on, the analysis on the whole family and, where asked
for, the sampled pair and its analysis, with the spec that ran.

Every field is in the artefact (``qft.h5``) or rebuilt from the spec on
reading (the requirements and the tracking spec), so a result read back
writes the same artefact and draws the same figures.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Optional

import numpy as np

from hydrosize.artefacts import StageResult

__all__ = ["QftResult", "SearchSummary"]

if TYPE_CHECKING:  # for the annotations only
    from hydrosize.lti import DiscreteFilter, PlantFamily, Zpk
    from hydrosize.qft.analysis import Analysis
    from hydrosize.qft.bounds import BoundSet
    from hydrosize.qft.discretise import SampledAnalysis
    from hydrosize.qft.requirements import Tracking
    from hydrosize.qft.templates import Template
    from hydrosize.specs import CaseSpec


@dataclass(frozen=True)
class SearchSummary:
    """What the automatic loop shaping reports.

    Attributes
    ----------
    rounds : int
        Cutting-plane rounds run.
    converged : bool
        The dense check passed.
    wall_time_s : float
        Time of the search, s.
    added_plants : int
        Plants the cuts added to the design template.
    starts_cost_db : tuple of float
        Each start's cost after its first global search, dB (the noise-band gain, or
        the high-frequency gain under ``cost: high_frequency_gain``; the spread over
        starts: the best goes on to the cutting planes).
    """

    rounds: int
    converged: bool
    wall_time_s: float
    added_plants: int
    starts_cost_db: tuple = ()


@dataclass(eq=False)
class QftResult(StageResult):
    """Everything ``qft-design`` found.

    It has no :meth:`failures`: a design or an analysis that misses a spec is
    a finding, not a failure (the published designs are analysed to show what
    they miss); the table and ``analysis.all_specs_met`` say it.

    Attributes
    ----------
    spec : CaseSpec
        The resolved case spec that ran.
    analysis_family : PlantFamily
        The plants the analysis checked (for an interval family, denser than the design's).
    requirements : list of Requirement
    tracking : Tracking or None
    template : Template
        The design plants at the final design frequencies.
    bounds : BoundSet
        On the phase grid (``qft.phase_step_deg``).
    controller, prefilter : Zpk
        C(s) (V per m/s) and F(s).
    search : SearchSummary or None
        The automatic search (None for a given controller).
    bound_margins_db : dict of str -> ndarray
        Each spec's margin from its bound at the design frequencies, dB.
    analysis : Analysis
    controller_discrete, prefilter_discrete : DiscreteFilter or None
        C(z), F(z) (``qft.discretise``).
    sampled : SampledAnalysis or None
    wall_time_s : float
        Time of the whole design, s.
    """

    KIND = "qft_design"
    LAYOUT = ("hydrosize.qft.artefact:fill_qft", "hydrosize.qft.artefact:read_qft_group")
    #: templates (figure 6.14), tracking_time (6.15), bounds (6.16), loop (6.17-6.18), closed_loop
    #: (6.19-6.20), nichols (M-contours, bounds, L_0) and sensitivity (|T|, |S| over the family
    #: against their specs).
    FIGURES = {name: f"hydrosize.qft.plots:{name}_figure" for name in
               ("templates", "tracking_time", "bounds", "loop", "closed_loop", "nichols", "sensitivity")}

    spec: CaseSpec
    analysis_family: PlantFamily
    requirements: list
    tracking: Optional[Tracking]
    template: Template
    bounds: BoundSet
    controller: Zpk
    prefilter: Zpk
    search: Optional[SearchSummary]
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

    def summary(self) -> list:
        """Console lines: the verdict (the headline), C(s), F(s), the pass/fail
        table of the controller that runs (the sampled one's first, where there is
        one, then the continuous design's), the bound margins, the loop's numbers
        and the sampled verdict."""
        a, m = self.analysis, self.analysis.metrics
        lines = [f"{self.verdict()}; {self.noise_band.describe()}, high-frequency gain {m.hf_gain_db:.1f} dB, "
                 f"crossover {m.crossover_rad_s:.3g} rad/s ({self.wall_time_s:.3g} s)",
                 f"C(s) = {self.controller.describe()}",
                 f"F(s) = {self.prefilter.describe()}"]
        if self.sampled is not None:
            from hydrosize.qft.analysis import rows_table

            # The table of the controller that runs first: the headline is its verdict.
            lines.append(f"the controller that runs, sampled every {self.controller_discrete.sample_time_s:g} s:")
            lines += rows_table(self.sampled.rows).splitlines()
            lines.append("the continuous design:")
        lines += a.table().splitlines()
        margins = ", ".join(f"{name} {np.min(values):.3g} dB" for name, values in self.bound_margins_db.items())
        lines.append(f"nominal loop's smallest margin from each bound at the design frequencies: {margins}")
        lines.append(f"high-frequency gain {m.hf_gain_db:.1f} dB (relative degree {m.relative_degree}); "
                     f"continuous {self.continuous_noise_band.describe()}; "
                     f"nominal crossover {m.crossover_rad_s:.4g} rad/s; PM {m.phase_margin_deg:.1f} deg")
        if self.sampled is not None:
            broken = ", ".join(self.sampled.broken) or "nothing"
            lines.append(f"sampled at {self.controller_discrete.sample_time_s:g} s "
                         f"({self.controller_discrete.method}): all specs met: {self.sampled.all_specs_met}; "
                         f"sampling breaks: {broken}")
        return lines

    @property
    def continuous_noise_band(self):
        """The continuous design C(s)'s noise-band gain (:class:`~hydrosize.qft.noise.NoiseBandGain`)."""
        from hydrosize.qft.noise import NoiseBandGain

        m = self.analysis.metrics
        return NoiseBandGain(m.noise_band_gain_db, m.noise_band_peak_rad_s, tuple(m.noise_band_rad_s))

    @property
    def noise_band(self):
        """The noise-band gain of the controller that runs (C(z) up to Nyquist when sampled):
        what the automatic search minimises (:mod:`hydrosize.qft.noise`)."""
        if self.sampled is not None and self.sampled.noise_band is not None:
            return self.sampled.noise_band
        return self.continuous_noise_band

    @property
    def all_specs_met(self) -> bool:
        """Every spec met by the controller that runs: the sampled one when a
        discretisation was asked for, else the continuous one."""
        return self.sampled.all_specs_met if self.sampled is not None else self.analysis.all_specs_met

    def _scope(self) -> str:
        a = self.analysis
        if a.over_box:
            methods = sorted({r.method for r in a.rows if r.worst_parameters})
            if any("not proven" in m for m in methods):
                return f"worst case a search found over the parameter box, not a proof: {', '.join(methods)}"
            return f"worst case over the whole parameter box: {', '.join(methods)}"
        return f"on the {a.plants} plants of the family, not a parameter box"

    def _worst_failing(self) -> str:
        a = self.analysis
        failing = [r for r in a.rows if r.required and not r.met]
        if not failing:
            return ""
        r = min(failing, key=lambda r: r.worst_margin if r.margin_units == "dB" else -np.inf)
        where = f" at {r.worst_frequency_rad_s:.4g} rad/s" if np.isfinite(r.worst_frequency_rad_s) else ""
        return f"; worst: {r.spec} {r.worst_margin:.4g} {r.margin_units}{where} with {a.describe_plant(r)}"

    def verdict(self) -> str:
        """The headline: ``all specs met: ...`` for the controller that runs (naming it when it is
        sampled), how far the verdict reaches (the whole parameter box, or the plants), and the
        worst failing spec with its plant."""
        continuous = f"{self._scope()}{self._worst_failing()}"
        if self.sampled is None:
            return f"all specs met: {self.analysis.all_specs_met} ({continuous})"
        broken = f": sampling breaks {', '.join(self.sampled.broken)}" if self.sampled.broken else ""
        return (f"all specs met: {self.sampled.all_specs_met} (the controller that runs, sampled every "
                f"{self.controller_discrete.sample_time_s:g} s{broken}, {self._sampled_scope()}; continuous: "
                f"{self.analysis.all_specs_met}, {continuous})")

    def _sampled_scope(self) -> str:
        n = self.analysis.plants
        if self.analysis.over_box:
            return (f"stability on the {n} plants, the frequency specs also over the whole box with the "
                    f"hold's fundamental")
        return f"checked on the {n} plants"

    def failures(self) -> list:
        """What makes the command exit 1: an automatic search that did not converge, or
        an automatic design whose controller that runs misses a spec (a given design
        that misses one is a finding, exit 0)."""
        out = []
        if self.search is not None and not self.search.converged:
            out.append(f"qft-design: the automatic search did not converge in {self.search.rounds} rounds: its "
                       f"controller fails the dense check (the table above says where); relax the specs, allow "
                       f"more controller poles and zeros, or check the family")
        elif self.search is not None and not self.all_specs_met:
            out.append(f"qft-design: the automatic design misses a spec on the controller that runs "
                       f"({self.verdict()}); the artefact says so (all_specs_met = false)")
        return out

    def metrics(self) -> dict:
        """Key numbers: all_specs_met (1 or 0: the controller that runs, see
        :attr:`all_specs_met`), continuous_specs_met, noise_band_gain_db (dB, the controller
        that runs, :attr:`noise_band`), hf_gain_db (dB), crossover_rad_s (rad/s) and
        phase_margin_deg (deg) of the nominal loop."""
        m = self.analysis.metrics
        return {"all_specs_met": float(self.all_specs_met), "continuous_specs_met": float(self.analysis.all_specs_met),
                "noise_band_gain_db": self.noise_band.gain_db, "hf_gain_db": m.hf_gain_db,
                "crossover_rad_s": m.crossover_rad_s,
                "phase_margin_deg": m.phase_margin_deg}

    def report_lines(self) -> list:
        """The case report's Markdown lines for this stage."""
        a, m = self.analysis, self.analysis.metrics
        return [f"- **{self.verdict()}**; {self.noise_band.describe()}; high-frequency gain {m.hf_gain_db:.1f} dB; "
                f"crossover {m.crossover_rad_s:.3g} rad/s; phase margin {m.phase_margin_deg:.1f}°; "
                f"robust-stability peak {m.robust_stability_peak_db:.2f} dB over {a.plants} plants"
                + (" (the continuous design's; the verdict is the sampled controller's)"
                   if self.sampled is not None else "")]
