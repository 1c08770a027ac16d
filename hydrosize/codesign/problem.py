"""The closed-loop sizing objective: a candidate circuit scored by the closed loop it makes.

>>> from hydrosize.specs import CaseSpec
>>> from hydrosize.codesign import ClosedLoopSizingProblem
>>> spec = CaseSpec.model_validate({
...     "circuit": {"configuration": 2},
...     "optimize": {"parameters": {"cbv_a.pilot_ratio": [0.5, 10]}, "objective": "closed_loop"},
...     "closed_loop": {"controller": {"gain": 300, "zeros_rad_s": [10], "integrators": 1},
...                     "loads_kg": [0], "references_m_s": [0.03], "duration_s": 1.0}})
>>> problem = ClosedLoopSizingProblem(spec)
>>> bool(problem(problem.baseline()) > 0)
True
"""
from __future__ import annotations

import numpy as np

from hydrosize.closedloop.run import (RETRACTION_INPUT, closed_loop_runs, loop_settings, retraction_controller,
                                     sampled_controller)
from hydrosize.errors import SpecError
from hydrosize.optimize.problem import OBJECTIVES, ValveSizingProblem
from hydrosize.specs import LoadedCase

__all__ = ["EXCESS_WEIGHT", "SCORE_TOLERANCE", "closed_loop_score", "ClosedLoopSizingProblem",
           "penalised_mean"]


def closed_loop_score(run, weights, duration_s: float) -> float:
    """One run's score: the weighted sum of its metrics (``optimize.closed_loop_weights``).

    The envelope violation counts in % of the step; a run that never settles counts
    ``duration_s`` of settling; a diverged run scores ``inf``.

    Parameters
    ----------
    run : ClosedLoopRun
        One run, with its step metrics.
    weights : ClosedLoopWeights
        Each metric's weight.
    duration_s : float
        The run's length, s: the settling time of a run that never settles.
    """
    if run.status != "ok":
        return float("inf")
    m = run.metrics
    settling = m["settling_time_s"] if np.isfinite(m["settling_time_s"]) else duration_s
    return float(weights.envelope_violation_pct * 100 * m.get("envelope_violation_m_s", 0.0)
                 / abs(run.reference_step_m_s)
                 + weights.overshoot_pct * m["overshoot_pct"] + weights.settling_time_s * settling
                 + weights.rms_jerk_m_s3 * m["rms_jerk_m_s3"] + weights.saturation_time_s * m["saturation_time_s"])


# Per unit of score by which a run is worse than its reference (summed over the runs): among the
# candidates that are worse somewhere, the less worse wins.
EXCESS_WEIGHT = 100.0
# A run counts as worse only by more than this much score: with the default weights, 0.001 % of the
# step (0.3 um/s at 0.03 m/s), far below what the envelope's check can mean physically; a valve a
# hair different moves a score by about that.
SCORE_TOLERANCE = 1e-3


def penalised_mean(scores, reference=None, excess_weight: float = EXCESS_WEIGHT) -> float:
    """The mean of ``scores``; with a ``reference`` (one score per run), a candidate worse than it
    at any run (by more than :data:`SCORE_TOLERANCE`) scores ``max(mean, mean of the reference)
    + excess_weight * total excess``.

    So the order is lexicographic: a candidate worse nowhere has a mean at most the reference's,
    and beats every candidate worse somewhere, however much lower that one's mean is.

    Parameters
    ----------
    scores : array_like
        The candidate's score at each run.
    reference : array_like, optional
        One score per run, in the same order (the sequential chain's); None: the plain mean.
    excess_weight : float, optional
        Penalty per unit of total excess over the reference; default :data:`EXCESS_WEIGHT`.
    """
    scores = np.asarray(scores, dtype=float)
    value = float(np.mean(scores))
    if reference is None:
        return value
    reference = np.asarray(reference, dtype=float)
    with np.errstate(invalid="ignore"):
        worse = np.where(scores > reference + SCORE_TOLERANCE, scores - reference, 0.0)
        excess = float(np.sum(np.nan_to_num(worse, nan=np.inf)))
    if excess > 0:
        value = max(value, float(np.mean(reference))) + excess_weight * excess
    return value


class ClosedLoopSizingProblem(ValveSizingProblem):
    """The mean closed-loop score (:func:`closed_loop_score`) of a candidate circuit over the
    ``closed_loop`` section's loads x reference steps, its controller and prefilter fixed.

    With ``reference_scores`` (one per run, in the runs' order: loads outer, steps inner), a
    run scoring worse than its reference adds :data:`EXCESS_WEIGHT` times the excess
    (:func:`penalised_mean`): the co-design's sizing, which must not make any run worse than
    the sequential chain's.

    A picklable callable for :func:`~hydrosize.optimize.minimize`, with the interface of
    :class:`~hydrosize.optimize.ValveSizingProblem` (the free parameters and their bounds
    come from the ``optimize`` section; its ``loads`` and ``signal`` are not used).

    Parameters
    ----------
    spec : CaseSpec
        The case, with ``optimize`` and ``closed_loop`` sections.
    base_dir : path-like, optional
        Folder for the spec's relative paths.
    reference_scores : array_like, optional
        One score per run no candidate may exceed (the sequential chain's).
    inputs : dict, optional
        ``{"qft-design": QftResult or path}`` (and the retraction's,
        :data:`~hydrosize.closedloop.run.RETRACTION_INPUT`): the pair(s) the loop runs where
        the section names none (a chain's designs, in memory).
    redesign : callable, optional
        ``redesign(spec) -> (sampled, retraction)``: the pair(s) designed for each candidate
        circuit (picklable; a co-design's :class:`~hydrosize.codesign.chain.CandidateRedesign`),
        None where no design could be made (the candidate then scores inf). Without it the
        pair(s) of ``inputs`` run every candidate.

    Raises
    ------
    SpecError
        No ``closed_loop`` section, no controller in it or in ``inputs`` (the search needs a
        fixed one), or ``target_rms_jerk_m_s3`` given.
    """

    objective_label, objective_unit = OBJECTIVES["closed_loop"][:2]

    def __init__(self, spec, base_dir=None, reference_scores=None, inputs=None, redesign=None):
        super().__init__(spec, base_dir)
        self.redesign = redesign
        self.reference_scores = None if reference_scores is None else np.asarray(reference_scores, dtype=float)
        inputs = inputs or {}
        case = LoadedCase(spec)
        section = case.section("closed_loop", "optimize (objective: closed_loop)", "docs/optimize.md")
        if section.controller is None and section.qft_artefact is None and inputs.get("qft-design") is None:
            raise SpecError("optimize.objective: closed_loop needs a fixed controller: give closed_loop.controller "
                            "or closed_loop.qft_artefact")
        if spec.optimize.target_rms_jerk_m_s3 is not None:
            raise SpecError("optimize.target_rms_jerk_m_s3: the objective is closed_loop, not the RMS jerk; leave "
                            "the target out")
        # The pairs, not the designs they came from, are kept: the problem is pickled to the workers.
        self.sampled = sampled_controller(section, base_dir, inputs.get("qft-design"))
        self.retraction = retraction_controller(section, base_dir, inputs.get(RETRACTION_INPUT))
        self.weights = spec.optimize.closed_loop_weights

    def run_scores(self, x) -> np.ndarray:
        """Each run's score at ``x``, in the runs' order.

        Parameters
        ----------
        x : array_like
            The free parameters' values, in :attr:`names` order.
        """
        spec = self.spec_at(x)
        settings = loop_settings(spec)
        sampled, retraction = self.sampled, self.retraction
        if self.redesign is not None:
            designed = self.redesign(spec)
            if designed is None:   # no controller could be designed for this circuit
                return np.full(len(spec.closed_loop.loads_kg) * len(spec.closed_loop.references_m_s), np.inf)
            sampled, retraction = designed
        runs = closed_loop_runs(spec, sampled, retraction, settings)
        duration = spec.closed_loop.duration_s
        return np.array([closed_loop_score(run, self.weights, duration) for run in runs])

    def __call__(self, x) -> float:
        scores = self.run_scores(x)
        if self.reference_scores is not None and self.reference_scores.shape != scores.shape:
            raise ValueError(f"{self.reference_scores.size} reference scores for {scores.size} runs")
        return penalised_mean(scores, self.reference_scores)
