"""The result of ``closed-loop``: every run, the sampled controller it ran, and its spec."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from hydrosize.artefacts import StageResult
from hydrosize.lti import DiscreteFilter, Zpk

__all__ = ["REPORT_METRICS", "ClosedLoopResult", "ClosedLoopRun", "SampledController"]

# The metrics the report's table shows, in its column order.
REPORT_METRICS = ("rise_time_s", "settling_time_s", "overshoot_pct", "steady_state_error_m_s", "saturation_time_s",
                  "rms_jerk_m_s3", "inside_envelope")


def _cell(row, key, fmt):
    # A diverged run has no metrics: it shows nan.
    value = row.get(key, float("nan"))
    return format(value, fmt) if isinstance(value, float) else str(value)


@dataclass
class SampledController:
    """What the sampled loop runs: C and F, continuous and sampled, and where they came from.

    Attributes
    ----------
    controller, prefilter : Zpk
        C(s) (V per m/s of error) and F(s).
    controller_discrete, prefilter_discrete : DiscreteFilter
        C(z) and F(z), the second-order sections the loop runs.
    source : str
        ``spec`` (the section's own C and F, sampled with its settings), or the
        ``qft.h5`` path (its stored sampled pair, or its continuous pair
        sampled with the section's settings where it stores none).
    """

    controller: Zpk
    prefilter: Zpk
    controller_discrete: DiscreteFilter
    prefilter_discrete: DiscreteFilter
    source: str


@dataclass
class ClosedLoopRun:
    """One reference step at one load, sampled at the controller rate (SI units).

    ``lower`` and ``upper`` are the T_L, T_U envelope (m/s), None without
    tracking bounds; ``metrics`` those of
    :func:`~hydrosize.closedloop.metrics.step_metrics`, empty for a run that
    diverged (``status="diverged"``, ``message`` says where).

    Attributes
    ----------
    load_kg : float
        The attached mass, kg.
    reference_step_m_s : float
        The reference velocity step, m/s (negative: retraction).
    t : ndarray
        Time, s, at the controller's samples.
    reference, filtered_reference : ndarray
        The reference and its prefiltered copy, m/s.
    v, x : ndarray
        Piston velocity (m/s) and position (m).
    error : ndarray
        The loop's error, m/s.
    command : ndarray
        The pump command, V.
    saturated : ndarray of bool
        Where the command hit ``closed_loop.saturation_v``.
    p_A, p_B : ndarray
        Chamber pressures, Pa.
    jerk : ndarray
        Jerk, m/s^3.
    lower, upper : ndarray or None
        The T_L, T_U envelope, m/s.
    metrics : dict
        Step-response metrics by name, with their unit in the name.
    status : str
        ``ok`` or ``diverged``.
    message : str
        Where and why a diverged run stopped.
    """

    load_kg: float
    reference_step_m_s: float
    t: np.ndarray
    reference: np.ndarray
    filtered_reference: np.ndarray
    v: np.ndarray
    x: np.ndarray
    error: np.ndarray
    command: np.ndarray
    saturated: np.ndarray
    p_A: np.ndarray
    p_B: np.ndarray
    jerk: np.ndarray
    lower: Optional[np.ndarray]
    upper: Optional[np.ndarray]
    metrics: dict = field(default_factory=dict)
    status: str = "ok"
    message: str = ""

    @property
    def name(self) -> str:
        """``<load>kg_<+/-reference>m_s``, the run's group name in the artefact."""
        return f"{self.load_kg:g}kg_{self.reference_step_m_s:+g}m_s"

    @property
    def direction(self) -> str:
        """``extension`` or ``retraction``."""
        return "extension" if self.reference_step_m_s > 0 else "retraction"

    @property
    def settled(self) -> bool:
        """True if the run finished inside the settling band."""
        return self.status == "ok" and bool(np.isfinite(self.metrics["settling_time_s"]))


@dataclass(eq=False)
class ClosedLoopResult(StageResult):
    """Every (load, reference step) run of a ``closed_loop`` section.

    Attributes
    ----------
    runs : list of ClosedLoopRun
        Loads outer, reference steps inner, as the section lists them.
    sampled : SampledController
        The C and F the runs ran.
    sample_rate_hz : float
        Controller sample rate, Hz.
    wall_time_s : float
        Time the runs took, s.
    spec : CaseSpec
        The resolved case spec that ran (the optimised circuit where one was given).
    retraction : SampledController or None
        The pair in force on negative references when the loop is scheduled by
        direction (``closed_loop.retraction``); ``sampled`` is then extension's.
    """

    KIND = "closed_loop"
    LAYOUT = ("hydrosize.closedloop.artefact:fill_closed_loop", "hydrosize.closedloop.artefact:read_closed_loop")
    FIGURES = {"": "hydrosize.closedloop.plots:closed_loop_figure"}

    runs: list
    sampled: SampledController
    sample_rate_hz: float
    wall_time_s: float
    spec: object
    retraction: Optional[SampledController] = None

    def table(self) -> list:
        """One row per run: load, reference, direction, status and every metric."""
        return [{"load_kg": r.load_kg, "reference_m_s": r.reference_step_m_s, "direction": r.direction,
                 "status": r.status, **r.metrics} for r in self.runs]

    def summary(self) -> list:
        """How many runs settled, then one table row per run."""
        scheduled = "" if self.retraction is None else (
            f"; scheduled by direction: extension's C and F from {self.sampled.source}, "
            f"retraction's from {self.retraction.source}")
        lines = [f"{sum(r.settled for r in self.runs)} of {len(self.runs)} runs settled{scheduled}",
                 f"{'load':>6} {'ref m/s':>8} {'status':>8} {'rise s':>7} {'settle s':>8} {'OS %':>7} "
                 f"{'ss err':>9} {'sat s':>6} {'envelope':>8}"]
        for row in self.table():
            lines.append(f"{row['load_kg']:6g} {row['reference_m_s']:+8.3f} {row['status']:>8} "
                         f"{_cell(row, 'rise_time_s', '7.3f')} {_cell(row, 'settling_time_s', '8.3f')} "
                         f"{_cell(row, 'overshoot_pct', '7.1f')} {_cell(row, 'steady_state_error_m_s', '9.2e')} "
                         f"{_cell(row, 'saturation_time_s', '6.2f')} {str(row.get('inside_envelope', '-')):>8}")
        return lines

    def failures(self) -> list:
        """One line per diverged run, then how many diverged; empty if none did."""
        failed = [r for r in self.runs if r.status != "ok"]
        if not failed:
            return []
        return [f"{r.name}: {r.message}" for r in failed] + [f"{len(failed)} of {len(self.runs)} runs diverged"]

    def metrics(self) -> dict:
        """Runs, diverged runs, the worst settling time (s), overshoot (%) and
        steady-state error (m/s) over the runs (NaN if any run has none), and
        1.0 if every run stayed inside the envelope."""
        ok = [r for r in self.runs if r.status == "ok"]

        def worst(key):
            values = [abs(r.metrics[key]) for r in ok if np.isfinite(r.metrics[key])]
            return float(max(values)) if values and len(values) == len(ok) else float("nan")
        return {"runs": len(self.runs), "diverged": len(self.runs) - len(ok),
                "worst_settling_time_s": worst("settling_time_s"), "worst_overshoot_pct": worst("overshoot_pct"),
                "worst_steady_state_error_m_s": worst("steady_state_error_m_s"),
                "all_inside_envelope": float(all(r.metrics.get("inside_envelope", False) for r in ok)
                                             and len(ok) == len(self.runs))}

    def report_lines(self) -> list:
        """A Markdown table: one row per run, status and the key metrics."""
        lines = ["| run | status | " + " | ".join(REPORT_METRICS) + " |", "|" + "---|" * (len(REPORT_METRICS) + 2)]
        for run in self.runs:
            values = []
            for key in REPORT_METRICS:
                value = run.metrics.get(key, np.nan)
                values.append(str(bool(value)) if key == "inside_envelope" and key in run.metrics
                              else f"{float(value):.3g}")
            lines.append(f"| {run.name} | {run.status} | " + " | ".join(values) + " |")
        return lines
