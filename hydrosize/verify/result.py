"""The result of ``verify``: the closed-loop runs of the grid and its pass/fail map."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from hydrosize.artefacts import StageResult
from hydrosize.closedloop.result import ClosedLoopResult

__all__ = ["GRID_METRICS", "NAMED_FAILURES", "VerificationResult"]

# The grid's metrics, in the artefact and the report: name -> the run metric it is.
GRID_METRICS = ("envelope_violation_m_s", "overshoot_pct", "settling_time_s", "saturation_time_s", "rms_jerk_m_s3")
# How many failing points the console names.
NAMED_FAILURES = 5


@dataclass(eq=False)
class VerificationResult(StageResult):
    """The ``verify`` grid: one closed-loop run per (direction, load, speed).

    Attributes
    ----------
    closed_loop : ClosedLoopResult
        The runs (loads outer, signed steps inner: extension's speeds, then retraction's).
    loads_kg, speeds_m_s : list of float
        The grid's axes.
    directions : list of str
        ``extension`` and/or ``retraction``.
    settling_band : float
        The envelope's tolerance, a fraction of the step (``closed_loop.settling_band``).
    spec : CaseSpec
        The resolved spec that ran.
    """

    KIND = "verification"
    LAYOUT = ("hydrosize.verify.artefact:fill_verification", "hydrosize.verify.artefact:read_verification")
    FIGURES = {"map": "hydrosize.verify.plots:map_figure", "worst": "hydrosize.verify.plots:worst_figure"}

    closed_loop: ClosedLoopResult
    loads_kg: list
    speeds_m_s: list
    directions: list
    settling_band: float
    spec: Optional[object] = None

    @property
    def shape(self) -> tuple:
        """``(directions, loads, speeds)``."""
        return len(self.directions), len(self.loads_kg), len(self.speeds_m_s)

    def run_at(self, direction: str, load_kg: float, speed_m_s: float):
        """The run at one grid point.

        Parameters
        ----------
        direction : {'extension', 'retraction'}
        load_kg : float
            The attached mass, kg.
        speed_m_s : float
            The reference speed, m/s (positive; the direction gives the sign).
        """
        sign = 1.0 if direction == "extension" else -1.0
        for run in self.closed_loop.runs:
            if run.load_kg == load_kg and run.reference_step_m_s == sign * speed_m_s:
                return run
        raise KeyError((direction, load_kg, speed_m_s))

    def grid(self, metric: str) -> np.ndarray:
        """``metric`` of every run on the ``(directions, loads, speeds)`` grid; NaN for a diverged run.

        Parameters
        ----------
        metric : str
            A name of :data:`GRID_METRICS`.
        """
        values = np.full(self.shape, np.nan)
        for i, direction in enumerate(self.directions):
            for j, load in enumerate(self.loads_kg):
                for k, speed in enumerate(self.speeds_m_s):
                    run = self.run_at(direction, load, speed)
                    if run.status == "ok" and metric in run.metrics:
                        values[i, j, k] = float(run.metrics[metric])
        return values

    @property
    def passed(self) -> np.ndarray:
        """True where the run stayed inside the envelope (within the settling band) and did not diverge."""
        passed = np.zeros(self.shape, dtype=bool)
        for i, direction in enumerate(self.directions):
            for j, load in enumerate(self.loads_kg):
                for k, speed in enumerate(self.speeds_m_s):
                    run = self.run_at(direction, load, speed)
                    passed[i, j, k] = run.status == "ok" and bool(run.metrics.get("inside_envelope", False))
        return passed

    def worst_runs(self, count: Optional[int] = None) -> list:
        """The runs ranked worst first: diverged, then by envelope violation as a fraction of the step.

        Parameters
        ----------
        count : int, optional
            How many; default all.
        """
        def badness(run):
            if run.status != "ok":
                return np.inf
            return run.metrics.get("envelope_violation_m_s", np.nan) / abs(run.reference_step_m_s)
        ranked = sorted(self.closed_loop.runs, key=lambda run: -np.nan_to_num(badness(run), nan=np.inf))
        return ranked if count is None else ranked[:count]

    def _describe(self, run) -> str:
        if run.status != "ok":
            return f"{run.name} ({run.direction}): {run.message}"
        m = run.metrics
        return (f"{run.name} ({run.direction}): outside the envelope by {1e3 * m['envelope_violation_m_s']:.3g} mm/s "
                f"(tolerance {1e3 * self.settling_band * abs(run.reference_step_m_s):.3g}), overshoot "
                f"{m['overshoot_pct']:.3g} %, settling {m['settling_time_s']:.3g} s")

    def summary(self) -> list:
        """The headline (how many points passed, the worst), then one map per direction."""
        passed = self.passed
        worst = self.worst_runs(1)[0]
        lines = [f"verify: {int(passed.sum())} of {passed.size} points inside the T_L/T_U envelope "
                 f"({len(self.loads_kg)} loads x {len(self.speeds_m_s)} speeds x {len(self.directions)} "
                 f"direction(s)); worst: {self._describe(worst)}"]
        violation = self.grid("envelope_violation_m_s")
        for i, direction in enumerate(self.directions):
            lines.append(f"  {direction}: envelope violation (mm/s; * outside) by load (rows) and speed (columns)")
            lines.append("  " + f"{'kg':>8}" + "".join(f"{s:>10g}" for s in self.speeds_m_s))
            for j, load in enumerate(self.loads_kg):
                cells = "".join(f"{1e3 * violation[i, j, k]:>9.3g}{' ' if passed[i, j, k] else '*'}"
                                for k in range(len(self.speeds_m_s)))
                lines.append("  " + f"{load:>8g}" + cells)
        return lines

    def failures(self) -> list:
        """The failing points, worst first (at most :data:`NAMED_FAILURES`), and how many; empty if all passed."""
        failed = [run for run in self.worst_runs() if not (run.status == "ok" and run.metrics.get("inside_envelope"))]
        if not failed:
            return []
        lines = [f"verify: {self._describe(run)}" for run in failed[:NAMED_FAILURES]]
        if len(failed) > NAMED_FAILURES:
            lines.append(f"verify: ... and {len(failed) - NAMED_FAILURES} more")
        return lines + [f"verify: {len(failed)} of {len(self.closed_loop.runs)} points fail the envelope"]

    def metrics(self) -> dict:
        """Points, points passed, and the worst envelope violation (mm/s) and overshoot (%) over the grid."""
        violation, overshoot = self.grid("envelope_violation_m_s"), self.grid("overshoot_pct")

        def worst(values, scale=1.0):
            return float(scale * np.max(values)) if np.all(np.isfinite(values)) else float("nan")
        return {"points": int(self.passed.size), "passed": int(self.passed.sum()),
                "worst_violation_mm_s": worst(violation, 1e3), "worst_overshoot_pct": worst(overshoot)}

    def report_lines(self) -> list:
        """Markdown: one pass/fail map per direction (violation in mm/s, FAIL where outside)."""
        violation, passed = self.grid("envelope_violation_m_s"), self.passed
        lines = [f"{int(passed.sum())} of {passed.size} points inside the envelope.", ""]
        for i, direction in enumerate(self.directions):
            lines += [f"**{direction}** (envelope violation, mm/s)", "",
                      "| load (kg) | " + " | ".join(f"{s:g} m/s" for s in self.speeds_m_s) + " |",
                      "|---|" + "---|" * len(self.speeds_m_s)]
            for j, load in enumerate(self.loads_kg):
                cells = [f"{1e3 * violation[i, j, k]:.3g}" + ("" if passed[i, j, k] else " FAIL")
                         for k in range(len(self.speeds_m_s))]
                lines.append(f"| {load:g} | " + " | ".join(cells) + " |")
            lines.append("")
        return lines
