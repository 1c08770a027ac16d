"""The result of ``optimize``: the search, the baseline and the optimised case, with its spec."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from hydrosize.artefacts import StageResult
from hydrosize.optimize.core import OptimizeResult
from hydrosize.optimize.problem import ValveSizingProblem, objective_of
from hydrosize.simulation import SimulationResult
from hydrosize.specs import CaseSpec

__all__ = ["optimised_x", "ValveSizingResult"]


@dataclass(eq=False)
class ValveSizingResult(StageResult):
    """A valve-sizing run, complete or interrupted (``result.incomplete``).

    Attributes
    ----------
    spec : CaseSpec
        The resolved case spec that ran.
    problem : ValveSizingProblem
        The objective: free parameters, bounds, loads.
    result : OptimizeResult
        The search, with every evaluation.
    baseline_x : ndarray
        The spec's own values of the free parameters (units per parameter).
    baseline_objective : float
        The objective there, in its unit (:attr:`objective`; inf: the baseline diverged).
    baseline_simulation, optimised_simulation : SimulationResult or None
        The runs at the first load before and after (None: it diverged).
    optimised_spec : CaseSpec
        The case with the optimised circuit, named ``<case>_optimised``.
    """

    KIND = "optimization"
    LAYOUT = ("hydrosize.optimize.artefact:fill_optimization", "hydrosize.optimize.artefact:read_optimization")
    # The baseline's and the optimised circuit's runs (``optimize.artefact.SIMULATION_GROUPS``) completed.
    FINITE = ("baseline/*", "optimised/*", "parameters/baseline")
    FIGURES = {"history": "hydrosize.optimize.plots:history_figure", "before_after": "hydrosize.optimize.plots:before_after_figure"}

    spec: CaseSpec
    problem: ValveSizingProblem
    result: OptimizeResult
    baseline_x: np.ndarray
    baseline_objective: float
    baseline_simulation: Optional[SimulationResult]
    optimised_simulation: Optional[SimulationResult]
    optimised_spec: CaseSpec

    @property
    def baseline_in_bounds(self) -> bool:
        """The baseline lies in the search's box (only then is it a candidate: the box is a constraint)."""
        return bool(np.all((self.baseline_x >= self.problem.lower) & (self.baseline_x <= self.problem.upper)))

    @property
    def kept_baseline(self) -> bool:
        """True when the baseline lies in the box and no candidate the search
        evaluated beat it: the optimised circuit is then the baseline's."""
        return self.baseline_in_bounds and not self.result.fun < self.baseline_objective

    @property
    def best_x(self) -> np.ndarray:
        """The optimised circuit's free parameters: the search's best, or the baseline if it is better."""
        return np.asarray(self.baseline_x) if self.kept_baseline else optimised_x(self.result, self.baseline_x)

    @property
    def best_objective(self) -> float:
        """The objective at :attr:`best_x` (never above the baseline's)."""
        return self.baseline_objective if self.kept_baseline else self.result.fun

    @property
    def best_parameters(self) -> dict:
        """The optimised circuit's free parameters by name (units per parameter)."""
        return dict(zip(self.problem.names, map(float, self.best_x)))

    @property
    def incomplete(self) -> bool:
        """True if the run was interrupted (``size_valves(..., resume=)`` carries it on)."""
        return self.result.incomplete

    @property
    def improvement_ratio(self) -> float:
        """Best objective over the baseline's (below 1: smoother; 1 when the baseline is kept)."""
        return self.best_objective / self.baseline_objective

    def handed_on_spec(self):
        """``optimised.yaml``: the case with the optimised circuit; none for an
        interrupted run, whose best point so far is no design to hand on."""
        if self.incomplete:
            return None
        return ("optimised.yaml", f"Optimised by hydrosize optimize ({self.result.method}, "
                f"{self.result.nfev} evaluations)", self.optimised_spec)

    @property
    def objective(self) -> tuple:
        """``(label, unit, description, column stem)`` of the objective (:data:`OBJECTIVES`)."""
        return objective_of(self.spec)

    def summary(self) -> list:
        """Console lines: the objective before and after, then the best point."""
        r = self.result
        label, unit = self.objective[:2]
        kept = ([f"  no candidate beat the baseline (the search's best: {r.fun:.5g} {unit}); the baseline is "
                 f"kept as the optimised circuit"] if self.kept_baseline else [])
        return ([f"{r.method}: {label} {self.baseline_objective:.5g} -> {self.best_objective:.5g} {unit} "
                 f"(ratio {self.improvement_ratio:.3f}) after {r.nfev} evaluations in {r.wall_time_s:.1f} s; "
                 f"{r.message}"] + kept
                + [f"  {name} = {value:.6g}" for name, value in self.best_parameters.items()])

    def failures(self) -> list:
        """For an interrupted run, the line saying what was saved (the command
        exits 130); none otherwise: a search always ends on a best point."""
        r = self.result
        if not r.incomplete:
            return []
        return [f"interrupted after {r.nfev} evaluations: best so far {r.fun:.5g} {self.objective[1]} "
                f"saved as incomplete; rerun with --resume to carry on"]

    def metrics(self) -> dict:
        """The sweep's numbers: the objective before and after (``baseline_rms_jerk_m_s3``,
        ``best_rms_jerk_m_s3``, or ``..._closed_loop_score``), their ratio, evaluations."""
        stem = self.objective[3]
        return {f"baseline_{stem}": self.baseline_objective, f"best_{stem}": self.best_objective,
                "ratio": self.improvement_ratio, "nfev": self.result.nfev}

    def report_lines(self) -> list:
        """The report's Markdown: the objective before and after, then a table of the parameters."""
        r = self.result
        label, unit = self.objective[:2]
        unit = unit.replace("^3", "³")  # Markdown reads better with the superscript
        lines = [f"- {r.method}: {label} {self.baseline_objective:.4g} → {self.best_objective:.4g} {unit} "
                 f"(ratio {self.improvement_ratio:.3f}), {r.nfev} evaluations in {r.wall_time_s:.0f} s; {r.message}"
                 + (" (**incomplete**)" if r.incomplete else "")
                 + (f"; no candidate beat the baseline (best {r.fun:.4g}), so it is kept" if self.kept_baseline
                    else ""),
                 "", "| parameter | baseline | optimised |", "|---|---|---|"]
        return lines + [f"| `{name}` | {b:.4g} | {x:.4g} |"
                        for name, b, x in zip(self.problem.names, self.baseline_x, self.best_x)]


def optimised_x(result: OptimizeResult, baseline_x, baseline_objective: float = float("inf"),
                lower=None, upper=None) -> np.ndarray:
    """The point the optimised circuit takes: the best evaluated if it beats
    the baseline's objective, else the baseline (also when no evaluation was
    finite: every circuit tried diverged). With ``lower``/``upper``, a
    baseline outside that box is no candidate (the box is a constraint).

    Parameters
    ----------
    result : OptimizeResult
        The search; its best point ``x`` and objective ``fun``.
    baseline_x : array_like
        The spec's own values of the free parameters (units per parameter).
    baseline_objective : float, optional
        The objective at ``baseline_x``; default inf (the best evaluated wins whenever
        it is finite).
    lower, upper : array_like, optional
        The search's box, shape like ``baseline_x``; both or neither.
    """
    baseline_x = np.asarray(baseline_x)
    if lower is not None and not np.all((baseline_x >= lower) & (baseline_x <= upper)):
        baseline_objective = float("inf")
    return np.asarray(result.x) if result.fun < baseline_objective else baseline_x
