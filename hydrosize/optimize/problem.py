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
from hydrosize.specs.circuit import circuit_with_values


# objective -> (label, unit, what it is, the sweep's column stem)
OBJECTIVES = {
    "rms_jerk": ("RMS jerk", "m/s^3", "weighted mean RMS jerk over the loads", "rms_jerk_m_s3"),
    "closed_loop": ("closed-loop score", "1", "mean over the closed_loop runs of the weighted closed-loop metrics",
                    "closed_loop_score"),
}


def objective_of(spec) -> tuple:
    """``(label, unit, description, column stem)`` of a case's sizing objective."""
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
        return circuit_with_values(self.spec.circuit, dict(zip(self.names, x)), self._circuit_data)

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
