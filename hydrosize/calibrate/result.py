"""The result of ``calibrate``: the estimates with their statistics and flags,
every record measured against simulated, and the calibrated case, with its spec."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrosize.artefacts import StageResult
from hydrosize.calibrate.fit import channel_metrics, model_verdict
from hydrosize.calibrate.records import Record
from hydrosize.specs import CaseSpec

__all__ = ["CalibrationResult", "RecordFit"]


@dataclass(eq=False)
class RecordFit:
    """One record and the simulation at the estimate.

    Attributes
    ----------
    record : Record
        What was measured.
    simulated : dict
        Channel -> simulated samples at the record's times (m, m/s, Pa).
    """

    record: Record
    simulated: dict

    def residual(self, channel: str) -> np.ndarray:
        """Simulated minus measured, in the channel's unit.

        Parameters
        ----------
        channel : str
            ``x``, ``v``, ``p_A`` or ``p_B``.
        """
        return self.simulated[channel] - self.record.measured[channel]

    def metrics(self) -> dict:
        """Channel -> ``{nrmse, tic, lag1}`` over the samples outside the windows left out (the section's and the cycles found) (see
        :func:`hydrosize.calibrate.fit.channel_metrics`)."""
        t = self.record.t_s
        kept = np.ones(t.size, dtype=bool)
        for start, end in self.record.windows_s:
            kept &= ~((t >= start) & (t <= end))
        return {channel: channel_metrics(self.record.measured[channel][kept], self.simulated[channel][kept])
                for channel in self.record.channels}


@dataclass(eq=False)
class CalibrationResult(StageResult):
    """A calibration: estimates of circuit parameters from rig records.

    Attributes
    ----------
    spec : CaseSpec
        The resolved case spec that ran.
    names : tuple of str
        The fitted parameters (dotted circuit paths).
    scales : tuple of str
        ``log`` or ``linear``: each parameter's fit space.
    lower, upper, start, estimate : ndarray
        Bounds, the case's values and the estimates, each parameter's unit.
    ties : dict
        Tied path -> the fitted path whose value it takes.
    start_cost, cost : float
        Half the sum of squared weighted residuals at the start and the estimate, -.
    improved : bool
        The fit did better than the start.
    nfev, simulations : int
        Residual evaluations of the search (least_squares' count) and
        simulator runs in all (the Jacobians', the start's and the final ones included).
    wall_time_s : float
        Of the fit, s.
    message : str
        least_squares' reason to stop, for the best start.
    start_points, start_estimates : ndarray
        (starts, p): where each start began and ended.
    start_costs : ndarray
        Each start's final cost.
    s2 : float
        Residual variance of the weighted residuals (about 1 when the noise levels are right).
    dof : int
        n - p.
    std, interval_low, interval_high : ndarray
        Standard deviation and 95 % interval of each estimate (inf/NaN: not seen).
    interval_method : tuple of str
        Per parameter, where its interval comes from: ``jacobian`` (the cost is quadratic over it),
        ``profile`` (flatter on a side, the profile along the linearised path gives that side) or
        ``""`` (not seen); see :func:`hydrosize.calibrate.fit.profile_intervals`.
    robust_ratio : ndarray
        Per parameter, the block-robust standard deviation over the classic one (the larger is used).
    covariance, correlation : ndarray
        (p, p): in the parameters' units, and -1 to 1.
    flags : tuple of str
        Why each estimate is not identifiable ("" where it is).
    records : list of RecordFit
        Each record measured and simulated at the estimate.
    calibrated_spec : CaseSpec
        The case with the estimates in its circuit, named ``<case>_calibrated``.
    """

    KIND = "calibration"
    LAYOUT = ("hydrosize.calibrate.artefact:fill_calibration", "hydrosize.calibrate.artefact:read_calibration")
    FIGURES = {"records": "hydrosize.calibrate.plots:records_figure", "parameters": "hydrosize.calibrate.plots:parameters_figure", "correlation": "hydrosize.calibrate.plots:correlation_figure"}

    spec: CaseSpec
    names: tuple
    scales: tuple
    lower: np.ndarray
    upper: np.ndarray
    ties: dict
    start: np.ndarray
    estimate: np.ndarray
    start_cost: float
    cost: float
    improved: bool
    nfev: int
    simulations: int
    wall_time_s: float
    message: str
    start_points: np.ndarray
    start_estimates: np.ndarray
    start_costs: np.ndarray
    s2: float
    dof: int
    std: np.ndarray
    interval_low: np.ndarray
    interval_high: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    flags: tuple
    records: list
    calibrated_spec: CaseSpec
    interval_method: tuple = ()
    robust_ratio: np.ndarray = None

    @property
    def estimates(self) -> dict:
        """The estimates by parameter, ties included (each parameter's unit)."""
        values = dict(zip(self.names, map(float, self.estimate)))
        return {**values, **{tie: values[target] for tie, target in self.ties.items()}}

    @property
    def verdict(self):
        """Whether the model explains the records (:func:`hydrosize.calibrate.fit.model_verdict`):
        s^2 against its range, each record's channels' residuals for structure."""
        lag1 = [(fit.record.name, channel, m["lag1"]) for fit in self.records for channel, m in fit.metrics().items()]
        return model_verdict(self.s2, self.dof, lag1)

    @property
    def model_adequate(self) -> bool:
        """The model explains the records (the artefact's ``model_adequate``); where it does not, the
        intervals do not hold and the calibrated circuit is not handed on."""
        return self.verdict.adequate

    @property
    def flagged(self) -> dict:
        """Parameter -> why it is not identifiable from these records (only those flagged)."""
        return {name: reason for name, reason in zip(self.names, self.flags) if reason}

    def handed_on_spec(self):
        """``calibrated.yaml``: the case with the estimates (the start values where the fit did not improve)."""
        note = "" if self.improved else "; it did not improve on the start, so these are the start values"
        if not self.model_adequate:
            note += "; THE MODEL DOES NOT FIT THE RECORDS (see calibrate.h5): no later stage takes this circuit"
        return ("calibrated.yaml", f"Calibrated by hydrosize calibrate ({len(self.names)} parameters, "
                f"{len(self.records)} records, cost {self.start_cost:.6g} -> {self.cost:.6g}{note})",
                self.calibrated_spec)

    def summary(self) -> list:
        """Console lines: the cost before and after, each estimate with its interval
        and flags, each record's fit."""
        lines = [f"calibrated {len(self.names)} parameters on {len(self.records)} records: cost "
                 f"{self.start_cost:.5g} -> {self.cost:.5g} (s^2 {self.s2:.3g}) after {self.nfev} evaluations, "
                 f"{self.simulations} simulations in {self.wall_time_s:.1f} s; {self.message}"]
        verdict = self.verdict
        lines.append("  the model fits the records (s^2 within its range, residuals without structure)"
                     if verdict.adequate else
                     "  THE MODEL DOES NOT FIT THE RECORDS: the intervals below do not hold; " + "; ".join(verdict.lines()))
        for k, name in enumerate(self.names):
            interval = (f"[{self.interval_low[k]:.4g}, {self.interval_high[k]:.4g}]"
                        if np.isfinite(self.interval_low[k]) else "[not seen]")
            method = self.interval_method[k] if k < len(self.interval_method) else ""
            source = {"profile": ", interval from the profile: the cost is flatter than quadratic"}.get(method, "")
            line = f"  {name} = {self.estimate[k]:.5g} {interval} (start {self.start[k]:.4g}{source})"
            lines.append(line + (f"  NOT IDENTIFIABLE: {self.flags[k]}" if self.flags[k] else ""))
        lines += [f"  {tie} = {target}" for tie, target in self.ties.items()]
        for fit in self.records:
            lines.append(f"  record {fit.record.name}: " + ", ".join(
                f"{channel} NRMSE {m['nrmse']:.3g} TIC {m['tic']:.3g} lag-1 {m['lag1']:+.2f}"
                for channel, m in fit.metrics().items()))
            for label, windows in (("limit-cycles (left out)", fit.record.cycles_s),
                                   ("the model limit-cycles and the record does not (left out)",
                                    fit.record.model_cycles_s)):
                if windows:
                    lines.append(f"    {label}: " + ", ".join(f"{a:.2f}-{b:.2f} s" for a, b in windows))
        return lines

    def failures(self) -> list:
        """Why the fit is no calibration (the command exits 1): it did not improve on its start, or
        the model does not explain the records; none otherwise."""
        out = []
        if not self.improved:
            out.append(f"the fit did not improve on its start (cost {self.start_cost:.6g} -> {self.cost:.6g} after "
                       f"{self.nfev} evaluations; {self.message}): calibrated.yaml holds the start values; raise "
                       f"calibrate.max_nfev, add starts, or check the records")
        verdict = self.verdict
        if not verdict.adequate:
            out.append("the model does not fit the records: " + "; ".join(verdict.lines())
                       + ". Its intervals do not hold; free the value the model gets wrong (or exclude what it "
                         "cannot model) and fit again")
        return out

    def metrics(self) -> dict:
        """The sweep's numbers: costs, s^2, evaluations, flagged count and the estimates by path."""
        return {"start_cost": self.start_cost, "cost": self.cost, "s2": self.s2,
                "model_adequate": float(self.model_adequate), "nfev": self.nfev,
                "simulations": self.simulations, "flagged": len(self.flagged), **self.estimates}

    def report_lines(self) -> list:
        """The report's Markdown: the cost line, then a table of the estimates."""
        lines = [f"- {self.summary()[0]}", "", "| parameter | start | estimate | 95 % interval | flag |",
                 "|---|---|---|---|---|"]
        for k, name in enumerate(self.names):
            lines.append(f"| `{name}` | {self.start[k]:.4g} | {self.estimate[k]:.4g} | "
                         f"{self.interval_low[k]:.4g} – {self.interval_high[k]:.4g} | {self.flags[k]} |")
        return lines
