"""Valve sizing (chapter 5): the RMS-jerk objective on the nonlinear model,
and the orchestration from a case spec's ``optimize`` section to a result.

>>> from hydrosize.specs import load_case
>>> from hydrosize.optimize.sizing import size_valves
>>> sized = size_valves(load_case("configs/pocv_high_load.yaml"))   # doctest: +SKIP
>>> sized.best_parameters                                           # doctest: +SKIP
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Optional

import numpy as np

from hydrosize.errors import SimulationDiverged
from hydrosize.optimize.core import OptimizeResult, minimize
from hydrosize.simulation import SimulationResult, simulate
from hydrosize.specs import CaseSpec, LoadedCase


class ValveSizingProblem:
    """The weighted mean RMS jerk of a case as a function of free circuit parameters.

    A picklable callable ``problem(x) -> float`` for :func:`minimize`. A
    simulation that diverges scores ``inf`` (ranked last).

    Parameters
    ----------
    spec : CaseSpec
        The case; its ``optimize`` section names the free parameters,
        bounds, loads and signal.
    base_dir : path-like, optional
        Folder for relative paths in the spec (a CSV signal).
    """

    def __init__(self, spec: CaseSpec, base_dir=None):
        if spec.optimize is None:
            raise ValueError("the case has no optimize section")
        self.spec = spec
        self.base_dir = base_dir
        settings = spec.optimize
        free = settings.free_parameters(spec.circuit)
        self.names = tuple(free)
        self.lower = np.array([b[0] for b in free.values()])
        self.upper = np.array([b[1] for b in free.values()])
        loads = settings.loads or [{"attached_mass_kg": spec.load.attached_mass_kg, "weight": 1.0}]
        loads = [dict(item) if isinstance(item, dict) else item.model_dump() for item in loads]
        self.masses_kg = np.array([item["attached_mass_kg"] for item in loads])
        self.weights = np.array([item["weight"] for item in loads])
        self.signal = settings.signal or spec.signal
        self._circuit_data = spec.circuit.model_dump()

    @property
    def bounds(self) -> list:
        """``[(lower, upper), ...]`` in :attr:`names` order."""
        return list(zip(self.lower, self.upper))

    def baseline(self) -> np.ndarray:
        """The spec's own values of the free parameters."""
        return np.array([_get(self.spec.circuit, name) for name in self.names])

    def circuit_at(self, x):
        """The circuit spec with the free parameters set to ``x``."""
        data = copy.deepcopy(self._circuit_data)
        for name, value in zip(self.names, x):
            *path, leaf = name.split(".")
            node = data
            for part in path:
                node = node[part]
            node[leaf] = float(value)
        return type(self.spec.circuit).model_validate(data)

    def case_at(self, x, mass_kg: Optional[float] = None) -> CaseSpec:
        """The case at ``x`` and one of the objective's loads (default the first)."""
        mass = self.masses_kg[0] if mass_kg is None else mass_kg
        load = self.spec.load.model_copy(update={"attached_mass_kg": float(mass)})
        return self.spec.model_copy(update={"circuit": self.circuit_at(x), "load": load,
                                            "signal": self.signal})

    def simulate_at(self, x, mass_kg: Optional[float] = None) -> SimulationResult:
        """One simulation of the objective's signal at ``x``."""
        return simulate(self.case_at(x, mass_kg), base_dir=self.base_dir)

    def __call__(self, x) -> float:
        total = 0.0
        circuit = self.circuit_at(x)
        for mass, weight in zip(self.masses_kg, self.weights):
            load = self.spec.load.model_copy(update={"attached_mass_kg": float(mass)})
            case = self.spec.model_copy(update={"circuit": circuit, "load": load, "signal": self.signal})
            try:
                total += weight * simulate(case, base_dir=self.base_dir).rms_jerk
            except SimulationDiverged:
                return float("inf")
        return float(total / self.weights.sum())


def _get(model, name):
    for part in name.split("."):
        model = getattr(model, part)
    return float(model)


@dataclass
class ValveSizingResult:
    """A valve-sizing run: the optimiser's result, the baseline and the optimised case."""

    problem: ValveSizingProblem
    result: OptimizeResult
    baseline_x: np.ndarray
    baseline_objective: float
    baseline_simulation: Optional[SimulationResult]
    optimised_simulation: Optional[SimulationResult]
    optimised_spec: CaseSpec

    @property
    def best_parameters(self) -> dict:
        """The best point found, by parameter name."""
        return dict(zip(self.problem.names, map(float, self.result.x)))

    @property
    def improvement_ratio(self) -> float:
        """Best objective over the baseline's (below 1: smoother)."""
        return self.result.fun / self.baseline_objective


def size_valves(case, *, workers: Optional[int] = None, resume: Optional[OptimizeResult] = None,
                progress=None, announce=None) -> ValveSizingResult:
    """Run a case's ``optimize`` section.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        A case with an ``optimize`` section.
    workers : int, optional
        Override the section's ``workers``.
    resume : OptimizeResult, optional
        An interrupted run of the same case, to carry on from.
    progress : callable, optional
        ``progress(nfev, f_best, stage)``, e.g. a progress bar.
    announce : callable, optional
        ``announce(problem, baseline_objective)`` once the baseline is
        evaluated, just before the search starts.

    Returns
    -------
    ValveSizingResult
        Interrupted runs come back with ``result.incomplete`` set and the
        best point so far.
    """
    if isinstance(case, LoadedCase):
        spec, base_dir, name = case.spec, case.base_dir, case.name
    else:
        spec, base_dir, name = case, None, case.name or "case"
    settings = spec.optimize
    problem = ValveSizingProblem(spec, base_dir)
    baseline_x = problem.baseline()
    baseline_objective = problem(baseline_x)
    if announce is not None:
        announce(problem, baseline_objective)
    if settings.method == "mnm":
        options = settings.mnm.model_dump()
        options["fatol"] = options.pop("fatol_m_s3")
        if options["adaptive"] is None:
            options["adaptive"] = len(problem.names) >= 5
    elif settings.method == "pso":
        options = settings.pso.model_dump()
    else:
        options = settings.cmaes.model_dump()
    result = minimize(problem, problem.bounds, method=settings.method, seed=settings.seed,
                      max_evals=settings.max_evals, workers=settings.workers if workers is None else workers,
                      target=settings.target_rms_jerk_m_s3, resume=resume, progress=progress, **options)
    best = result.x if np.isfinite(result.fun) else baseline_x
    optimised_spec = spec.model_copy(update={"circuit": problem.circuit_at(best),
                                             "name": f"{name}_optimised"})
    return ValveSizingResult(
        problem=problem, result=result, baseline_x=baseline_x, baseline_objective=baseline_objective,
        baseline_simulation=_simulate_or_none(problem, baseline_x),
        optimised_simulation=_simulate_or_none(problem, best),
        optimised_spec=CaseSpec.model_validate(optimised_spec.model_dump()))


def _simulate_or_none(problem, x):
    # A circuit that diverges (a baseline outside the stable region) has no
    # simulation to keep; its objective is already inf.
    try:
        return problem.simulate_at(x)
    except SimulationDiverged:
        return None
