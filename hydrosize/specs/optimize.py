"""The ``optimize`` section: valve sizing by RMS-jerk minimisation (chapter 5)."""
from __future__ import annotations

from typing import Literal, Optional, Union

from pydantic import Field

from hydrosize.specs.base import Section, WorkerCount
from hydrosize.specs.params import parameter
from hydrosize.specs.signal import SignalSpec

__all__ = ["METHOD_OPTIONS", "TABLE_5_1_BOUNDS",
           "ClosedLoopWeights", "CmaesOptions", "MnmOptions", "OptimizeLoad",
           "OptimizeSpec", "PsoOptions"]

# Table 5.1: the search space of each configuration, by circuit parameter.
TABLE_5_1_BOUNDS = {
    1: {"pocv_a.pilot_ratio": (1.0, 5.0), "pocv_b.pilot_ratio": (1.0, 5.0),
        "pocv_a.cracking_pressure_pa": (0.3e5, 7.0e5), "pocv_b.cracking_pressure_pa": (0.3e5, 7.0e5),
        "pocv_a.full_open_pressure_pa": (0.75e5, 17.5e5), "pocv_b.full_open_pressure_pa": (0.75e5, 17.5e5),
        "pocv_a.max_area_m2": (0.10e-4, 0.44e-4), "pocv_b.max_area_m2": (0.10e-4, 0.44e-4),
        "pocv_a.area_gain_m2_per_pa": (2.0e-11, 5.0e-10), "pocv_b.area_gain_m2_per_pa": (2.0e-11, 5.0e-10)},
    2: {"cbv_a.pilot_ratio": (0.5, 10.0), "cbv_b.pilot_ratio": (0.5, 10.0),
        "cbv_a.screw_turns": (0.0, 5.0), "cbv_b.screw_turns": (0.0, 5.0)},
}


class OptimizeLoad(Section):
    """One load of the design objective and its weight."""

    attached_mass_kg: float = Field(ge=0, le=1e5, description="Attached mass, kg.")
    weight: float = Field(1.0, gt=0, le=1e6, description="Weight in the weighted mean RMS jerk, -.")


class MnmOptions(Section):
    """Settings of MNM (section 5.3; docs/optimize.md)."""

    start: Literal["centroid", "baseline"] = Field(
        "centroid", description="Where the first local run starts: the box's centroid (the thesis), or the circuit's "
                                "own values (a refinement of a design in hand; the co-design's sizing).")
    beta_b: float = Field(4.0, ge=1, le=1e3, description="Simplex-size coefficient beta_B (eq. 5.10): edges are the box width over it, -.")
    restarts: Literal["global", "thesis"] = Field("global", description="Next start after a local run: global (the thesis's projection while runs find new minima, then seeded line restarts through the best minimum and points covering the box, until the budget) or thesis (section 5.3 exactly, deterministic; reproduces chapter 5).")
    max_restarts: Optional[int] = Field(None, ge=1, le=100_000, description="Local runs in all, the first (from the box centroid, or mnm.start) included; default 15 (the thesis's) for the thesis rule or without max_evals, else until the budget is spent.")
    xatol: float = Field(1e-3, gt=0, le=1, description="A local run has converged when its simplex spans less than this fraction of the box ...")
    fatol_m_s3: float = Field(0.05, ge=0, description="... and its RMS-jerk values lie within this of the best, m/s^3.")
    max_local_evals: Optional[int] = Field(None, ge=2, description="Evaluation cap of each local run; default 200 n.")
    adaptive: Optional[bool] = Field(None, description="Dimension-dependent Nelder-Mead coefficients (Gao & Han 2012); default: on for 5 or more parameters.")


class PsoOptions(Section):
    """Settings of the SPSO-2011 swarm."""

    swarm_size: int = Field(40, ge=2, le=10000, description="Particles.")
    max_iter: int = Field(200, ge=1, le=100000, description="Iterations at most.")
    informants: int = Field(3, ge=1, le=100, description="Particles each one informs.")
    patience: int = Field(30, ge=1, description="Stop after this many iterations without improvement.")
    polish: bool = Field(True, description="Refine the best point by a bounded Nelder-Mead.")


class CmaesOptions(Section):
    """Settings of BIPOP-CMA-ES (the ``cma`` package)."""

    sigma0: float = Field(0.25, gt=0, le=1, description="Initial step size as a fraction of the box.")
    restarts: Optional[int] = Field(None, ge=0, le=1000, description="Restarts with changing population sizes; default 9 without a budget, and until the budget is spent with one.")
    bipop: bool = Field(True, description="BIPOP's two restart regimes.")
    popsize_factor: float = Field(2.0, ge=0.5, le=100, description="First population as a multiple of cma's default 4 + 3 ln n (2: Rastrigin-4 8/10 at 10 000 evaluations instead of 3/10).")


class ClosedLoopWeights(Section):
    """Weights of the closed-loop sizing objective (``objective: closed_loop``): each run's score is
    their weighted sum, and the objective is the mean over the runs."""

    envelope_violation_pct: float = Field(1.0, ge=0, description="Per % of the step by which the velocity leaves the T_L/T_U envelope.")
    overshoot_pct: float = Field(0.0, ge=0, description="Per % of overshoot.")
    settling_time_s: float = Field(0.0, ge=0, description="Per second of settling time (a run that never settles counts its whole duration).")
    rms_jerk_m_s3: float = Field(0.0, ge=0, description="Per m/s^3 of RMS jerk.")
    saturation_time_s: float = Field(0.0, ge=0, description="Per second of saturated command.")


#: Each optimiser method's options section, by the method's name: the spec's side of
#: :data:`hydrosize.optimize.core.METHODS` (a new method is an entry in each).
METHOD_OPTIONS = {"mnm": MnmOptions, "pso": PsoOptions, "cmaes": CmaesOptions}


class OptimizeSpec(Section):
    """Valve sizing: minimise the weighted mean RMS jerk over free circuit parameters (chapter 5)."""

    parameters: Optional[Union[list[str], dict[str, Optional[tuple[float, float]]]]] = Field(
        None,
        description="Free parameters by dotted path: a circuit field from the circuit (pocv_a.pilot_ratio) or from "
                    "the root (circuit.pocv_a.pilot_ratio), a load field from the root (load.arm_mass_kg); as a list "
                    "or as path: [lower, upper]; a valve parameter without bounds takes Table 5.1's. Default: "
                    "Table 5.1's full set for the configuration (10 for configuration 1, 4 for 2).")
    loads: Optional[list[OptimizeLoad]] = Field(
        None, min_length=1, description="Loads of the objective with weights; default the case's load alone.")
    signal: Optional[SignalSpec] = Field(None, description="Command of every evaluation; default the case's signal.")
    method: Literal[tuple(METHOD_OPTIONS)] = Field(
        "mnm", description="mnm: globalised bounded Nelder-Mead with deterministic restarts (the thesis's); "
                           "pso: particle swarm; cmaes: BIPOP-CMA-ES (fastest on the first guesses' 10-parameter problem, "
                           "docs/benchmarks.md).")
    objective: Literal["rms_jerk", "closed_loop"] = Field(
        "rms_jerk", description="rms_jerk: the weighted mean RMS jerk of the signal over the loads (chapter 5); "
                                "closed_loop: the weighted closed-loop metrics of the case's closed_loop section "
                                "(its controller fixed, its loads x reference steps), docs/optimize.md.")
    closed_loop_weights: ClosedLoopWeights = Field(default_factory=ClosedLoopWeights,
                                                   description="Weights of objective: closed_loop.")
    seed: int = Field(0, ge=0, description="Seed of MNM's covering restarts and of PSO's and CMA-ES's generators (MNM's thesis rule uses none).")
    max_evals: Optional[int] = Field(None, ge=1, le=10_000_000, description="Evaluation budget (simulations per load count once).")
    target_rms_jerk_m_s3: Optional[float] = Field(None, ge=0, description="Stop once the objective reaches this, m/s^3.")
    workers: WorkerCount = Field(-1, description="Worker processes; -1: every core. The result does not depend on it.")
    mnm: MnmOptions = Field(default_factory=MnmOptions)
    pso: PsoOptions = Field(default_factory=PsoOptions)
    cmaes: CmaesOptions = Field(default_factory=CmaesOptions)

    def free_parameters(self, spec) -> tuple:
        """The free parameters of the case ``spec`` (a :class:`~hydrosize.specs.CaseSpec`), checked.

        Parameters
        ----------
        spec : CaseSpec
            The case, with a circuit: its configuration picks Table 5.1's parameters and
            bounds, and decides which fields exist.

        Returns
        -------
        tuple of Parameter
            In the section's order (Table 5.1's where it names none); bounds from
            the section, or Table 5.1's for a valve parameter given without.

        Raises
        ------
        ValueError
            A name that is not a number field of the circuit or the load (or one
            a search refuses, :data:`hydrosize.specs.params.REFUSED`), inverted
            bounds, or bounds outside the field's physical range.
        """
        table = TABLE_5_1_BOUNDS[spec.circuit.configuration]
        if self.parameters is None:
            chosen = dict(table)
        elif isinstance(self.parameters, list):
            chosen = {name: None for name in self.parameters}
        else:
            chosen = dict(self.parameters)
        if not chosen:
            raise ValueError("optimize.parameters: name at least one free parameter")
        resolved = []
        for name, bounds in chosen.items():
            where = f"optimize.parameters.{name}"
            if bounds is None:
                bounds = table.get(name) or table.get(name.removeprefix("circuit."))
                if bounds is None:
                    parameter(spec, name, None, where=where)  # a name that is no field says so first
                    raise ValueError(f"{where}: Table 5.1 gives no bounds for it; give them as [lower, upper]")
            resolved.append(parameter(spec, name, bounds, where=where, scale="linear"))
        _distinct_paths(resolved, "optimize.parameters")
        return tuple(resolved)


def _distinct_paths(parameters, where: str) -> None:
    """ValueError if two names of a search section reach one field (``cbv_a.screw_turns`` and
    ``circuit.cbv_a.screw_turns``)."""
    seen = {}
    for item in parameters:
        if item.path in seen:
            raise ValueError(f"{where}: {seen[item.path]!r} and {item.name!r} name the same field, {item.path}")
        seen[item.path] = item.name
