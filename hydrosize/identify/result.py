"""The result of ``identify``: every case (record, frequency response, fit,
time-domain check, flags) and the plant family built from them, with the spec."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from hydrosize.artefacts import StageResult
from hydrosize.identify.experiments import ExperimentRecord
from hydrosize.identify.fit import INTERVAL_Z, TimeDomainCheck, TransferFunctionFit
from hydrosize.identify.frf import FrequencyResponse
from hydrosize.lti import PlantFamily

__all__ = ["CaseIdentification", "IdentificationResult"]


@dataclass
class CaseIdentification:
    """One case: its record, frequency response, fit, time-domain check and flags.

    ``frf``, ``fit`` and ``check`` are None where the experiment gave no record.

    Attributes
    ----------
    record : ExperimentRecord
        The chirp experiment (command and velocity) and its load and amplitude.
    frf : FrequencyResponse or None
        The composite H1 estimate with its coherence.
    fit : TransferFunctionFit or None
        The transfer function fitted to it.
    check : TimeDomainCheck or None
        The fit driven by the record's command, against the measured velocity.
    flags : list of str
        Why the case is kept out of the family (empty: it is in).
    """

    record: ExperimentRecord
    frf: Optional[FrequencyResponse] = None
    fit: Optional[TransferFunctionFit] = None
    check: Optional[TimeDomainCheck] = None
    flags: list = field(default_factory=list)

    @property
    def name(self) -> str:
        """The case name."""
        return self.record.name


@dataclass(eq=False)
class IdentificationResult(StageResult):
    """Every case and the family built from them.

    Attributes
    ----------
    cases : list of CaseIdentification
        In experiment order (the grid's, or the measured files').
    family : PlantFamily
        The fitted plants (m/s per V), with the flagged and excluded cases.
    source : str
        ``model`` or ``measured``.
    wall_time_s : float
        Time the identification took, s.
    spec : CaseSpec or None
        The resolved case spec that ran (None for records identified with
        :func:`~hydrosize.identify.run.identify_records`; writing needs it).
    """

    KIND = "identification"
    LAYOUT = ("hydrosize.identify.artefact:fill_identification", "hydrosize.identify.artefact:read_identification")
    # The family the QFT stage designs on.
    FINITE = ("family/num", "family/den")

    cases: list
    family: PlantFamily
    source: str = "model"
    wall_time_s: float = float("nan")
    spec: Optional[object] = None

    def fitted(self) -> list:
        """The cases with a frequency response and a fit (the experiment ran)."""
        return [c for c in self.cases if c.fit is not None]

    def summary(self) -> list:
        """Console lines: the headline, one line per case, the family's coefficient ranges."""
        lines = [f"{len(self.cases)} cases ({self.source}) in {self.wall_time_s:.1f} s; "
                 f"family of {len(self.family.case_names)} plants"]
        for c in self.cases:
            if c.fit is None:
                lines.append(f"  {c.name:24s} FLAGGED: {'; '.join(c.flags)}")
                continue
            loose = [n for n, bad in zip(c.fit.names, c.fit.insensitive) if bad]
            text = f"  {c.name:24s} J {c.fit.cost:7.3g}  TIC {c.check.tic:5.3f}  points {c.fit.n_points:3d}"
            if loose:
                text += f"  not determined: {', '.join(loose)}"
            if c.flags:
                text += f"  FLAGGED: {'; '.join(c.flags)}"
            lines.append(text)
            if c.fit.n_points:
                band = f"{c.fit.omega_rad_s.min():.3g}-{c.fit.omega_rad_s.max():.3g} rad/s"
                lines.append("    " + ", ".join(f"{name} {value:.4g} +/- {half:.2g}"
                                                for name, value, half in zip(c.fit.names, c.fit.values,
                                                                             INTERVAL_Z * c.fit.standard_error))
                             + f" (95 % intervals from the record's noise); coherent band {band}")
        lines += [f"  {name}: {low:.5g} .. {high:.5g}" for name, (low, high) in self.family.ranges.items()]
        return lines

    def failures(self) -> list:
        """An empty family (no case gave a usable fit): nothing for ``qft-design``."""
        if self.family.case_names:
            return []
        if any(c.fit is not None and c.fit.n_points for c in self.cases):
            return [f"identify: every one of the {len(self.cases)} cases was kept out of the family by its flags "
                    "(see them above); the family is empty"]
        return [f"identify: none of the {len(self.cases)} cases gave a usable fit; the family is empty "
                "(see the flags above)"]

    def metrics(self) -> dict:
        """Cases, flagged cases, and the worst cost J and TIC over the fitted cases."""
        fitted = self.fitted()
        return {"cases": len(self.cases), "flagged": sum(1 for c in self.cases if c.flags),
                "worst_cost_J": _worst([c.fit.cost for c in fitted]),
                "worst_tic": _worst([c.check.tic for c in fitted])}

    def report_lines(self) -> list:
        """Markdown: a table of every case's J, TIC and flag, then the family's ranges."""
        lines = ["| case | J | TIC | flagged |", "|---|---|---|---|"]
        for c in self.cases:
            cost, tic = (c.fit.cost, c.check.tic) if c.fit is not None else (np.nan, np.nan)
            lines.append(f"| {c.name} | {cost:.3g} | {tic:.3g} | {'yes' if c.flags else 'no'} |")
        lines += ["", "Family ranges: " + ", ".join(
            f"{name} {low:.4g}…{high:.4g}" for name, (low, high) in self.family.ranges.items())]
        return lines

    def figure_names(self) -> list:
        """``bode_<case>`` per fitted case, ``all_cases`` and ``time_check`` if any, ``family`` if it has members."""
        fitted = [c.name for c in self.fitted()]
        names = [f"bode_{name}" for name in fitted]
        if fitted:
            names += ["all_cases", "time_check"]
        if self.family.case_names:
            names.append("family")
        return names

    def _figure(self, name):
        from hydrosize.identify import plots

        if name == "all_cases":
            return plots.all_cases_figure(self.fitted())
        if name == "time_check":
            return plots.time_check_figure(self.fitted())
        if name == "family":
            return plots.family_figure(self.family)
        case = next(c for c in self.fitted() if f"bode_{c.name}" == name)
        return plots.bode_figure(case)


def _worst(values) -> float:
    """The largest finite value, NaN if there is none."""
    finite = [v for v in values if np.isfinite(v)]
    return float(max(finite)) if finite else float("nan")
