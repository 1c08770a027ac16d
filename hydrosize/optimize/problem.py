"""Valve sizing (chapter 5): the weighted mean RMS jerk of a case on the
nonlinear model as a function of its free circuit parameters.

>>> from hydrosize.specs import load_case
>>> from hydrosize.optimize import ValveSizingProblem
>>> problem = ValveSizingProblem(load_case("configs/pocv_pilot_ratio.yaml").spec)
>>> problem.names
('pocv_a.pilot_ratio', 'pocv_b.pilot_ratio')
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from hydrosize.errors import SimulationDiverged
from hydrosize.simulation import SimulationResult, simulate
from hydrosize.specs import CaseSpec, LoadedCase
from hydrosize.specs.params import section_of, value_at, with_values

__all__ = ["OBJECTIVES", "PROBLEM_TYPES", "objective_of", "problem_type_of", "ValveSizingProblem"]


# objective -> (label, unit, what it is, the sweep's column stem)
OBJECTIVES = {
    "rms_jerk": ("RMS jerk", "m/s^3", "weighted mean RMS jerk over the loads", "rms_jerk_m_s3"),
    "closed_loop": ("closed-loop score", "1", "mean over the closed_loop runs of the weighted closed-loop metrics",
                    "closed_loop_score"),
}


#: objective -> the problem type that scores a candidate, ``"module:Class"`` (called
#: ``Class(spec, base_dir)``, the interface of :class:`ValveSizingProblem`): named, not imported,
#: because the closed loop's sits above this package (it composes optimize and closed-loop).
PROBLEM_TYPES = {
    "rms_jerk": "hydrosize.optimize.problem:ValveSizingProblem",
    "closed_loop": "hydrosize.codesign.problem:ClosedLoopSizingProblem",
}


def problem_type_of(objective: str):
    """The problem type of an ``optimize.objective`` (:data:`PROBLEM_TYPES`).

    Parameters
    ----------
    objective : {"rms_jerk", "closed_loop"}
        The ``optimize`` section's ``objective``.
    """
    from hydrosize.artefacts import named

    return named(PROBLEM_TYPES[objective])


def objective_of(spec) -> tuple:
    """``(label, unit, description, column stem)`` of a case's sizing objective.

    Parameters
    ----------
    spec : CaseSpec
        The case; its ``optimize.objective`` (``"rms_jerk"`` without an ``optimize`` section).
    """
    return OBJECTIVES[spec.optimize.objective if spec.optimize is not None else "rms_jerk"]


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

    Raises
    ------
    SpecError
        The spec has no ``optimize`` section.
    """

    #: What the objective is and its unit (:data:`OBJECTIVES`), for messages, figures and the artefact.
    objective_label, objective_unit = OBJECTIVES["rms_jerk"][:2]

    def __init__(self, spec: CaseSpec, base_dir=None):
        settings = LoadedCase(spec).section("optimize", "optimize", "docs/optimize.md")
        self.spec = spec
        self.base_dir = base_dir
        self.parameters = settings.free_parameters(spec)
        self.names = tuple(p.name for p in self.parameters)
        self.paths = tuple(p.path for p in self.parameters)
        self.lower = np.array([p.lower for p in self.parameters])
        self.upper = np.array([p.upper for p in self.parameters])
        loads = settings.loads or [{"attached_mass_kg": spec.load.attached_mass_kg, "weight": 1.0}]
        loads = [dict(item) if isinstance(item, dict) else item.model_dump() for item in loads]
        self.masses_kg = np.array([item["attached_mass_kg"] for item in loads])
        self.weights = np.array([item["weight"] for item in loads])
        self.signal = settings.signal or spec.signal
        self._dumped = {section: getattr(spec, section).model_dump()
                        for section in {section_of(path)[0] for path in self.paths}}

    @property
    def bounds(self) -> list:
        """``[(lower, upper), ...]`` in :attr:`names` order."""
        return list(zip(self.lower, self.upper))

    def baseline(self) -> np.ndarray:
        """The spec's own values of the free parameters."""
        return np.array([float(value_at(self.spec, path)) for path in self.paths])

    def spec_at(self, x) -> CaseSpec:
        """The case with the free parameters set to ``x`` (its own load and signal).

        Parameters
        ----------
        x : array_like
            The free parameters' values, in :attr:`names` order.
        """
        return with_values(self.spec, {path: float(value) for path, value in zip(self.paths, x)}, dumped=self._dumped)

    def circuit_at(self, x):
        """The circuit spec with the free parameters set to ``x``.

        Parameters
        ----------
        x : array_like
            The free parameters' values, in :attr:`names` order.
        """
        return self.spec_at(x).circuit

    def case_at(self, x, mass_kg: Optional[float] = None) -> CaseSpec:
        """The case at ``x`` and one of the objective's loads.

        Parameters
        ----------
        x : array_like
            The free parameters' values, in :attr:`names` order.
        mass_kg : float, optional
            The attached mass, kg; default the objective's first load.
        """
        return self._at_load(self.spec_at(x), self.masses_kg[0] if mass_kg is None else mass_kg)

    def _at_load(self, spec: CaseSpec, mass_kg: float) -> CaseSpec:
        load = spec.load.model_copy(update={"attached_mass_kg": float(mass_kg)})
        return spec.model_copy(update={"load": load, "signal": self.signal})

    def simulate_at(self, x, mass_kg: Optional[float] = None) -> SimulationResult:
        """One simulation of the objective's signal at ``x``.

        Parameters
        ----------
        x : array_like
            The free parameters' values, in :attr:`names` order.
        mass_kg : float, optional
            The attached mass, kg; default the objective's first load.
        """
        return simulate(self.case_at(x, mass_kg), base_dir=self.base_dir)

    def __call__(self, x) -> float:
        total = 0.0
        spec = self.spec_at(x)
        for mass, weight in zip(self.masses_kg, self.weights):
            try:
                total += weight * simulate(self._at_load(spec, mass), base_dir=self.base_dir).rms_jerk
            except SimulationDiverged:
                return float("inf")
        return float(total / self.weights.sum())
