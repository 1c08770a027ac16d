"""The ``optimize.h5`` layout (``kind="optimization"``).

Root attributes: the objective at the best point and the baseline (in ``objective_units``),
the counts, the method and its message, ``incomplete``, and
``optimised_spec_yaml`` (the case with the optimised circuit).
``parameters/`` holds the names, best, baseline and bounds of the free
parameters and the objective's loads; ``history/`` every evaluation in
order; ``runs/`` the optimiser's stages; ``baseline/`` and ``optimised/``
the simulation at the first load (the simulation layout; absent where it
diverged).
"""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts import put_dataset, read_spec, text, texts
from hydrosize.optimize.core import OptimizeResult, RunRecord
from hydrosize.optimize.problem import ValveSizingProblem
from hydrosize.optimize.result import ValveSizingResult, optimised_x
from hydrosize.simulation import SimulationResult
from hydrosize.simulation.artefact import read_series, write_series
from hydrosize.specs import CaseSpec

__all__ = ["PER_PARAMETER", "SIMULATION_GROUPS", "fill_optimization", "read_optimised_spec",
           "read_optimization", "read_optimize_result", "read_simulations"]

PER_PARAMETER = "per parameter (see names)"
SIMULATION_GROUPS = ("baseline", "optimised")


def fill_optimization(f, sized):
    """The whole ``optimize.h5`` layout of ``sized`` (a :class:`~hydrosize.optimize.ValveSizingResult`).

    Parameters
    ----------
    f : h5py.File
        The artefact, open for writing.
    sized : ValveSizingResult
        The valve-sizing run to write.
    """
    result, problem = sized.result, sized.problem
    f.attrs.update({
        "best_objective": result.fun, "baseline_objective": sized.baseline_objective,
        "optimised_objective": sized.best_objective, "kept_baseline": bool(sized.kept_baseline),
        "objective_units": sized.objective[1], "objective": sized.objective[2],
        "nfev": result.nfev, "ncalls": result.ncalls, "nit": result.nit,
        "wall_time_s": result.wall_time_s, "method": result.method, "message": result.message,
        "success": bool(result.success), "incomplete": bool(result.incomplete),
        "optimised_spec_yaml": sized.optimised_spec.to_yaml(),
    })
    parameters = f.create_group("parameters")
    put_dataset(parameters, "names", np.array(problem.names), "1")
    for key, values in (("best", result.x), ("optimised", sized.best_x), ("baseline", sized.baseline_x),
                        ("lower", problem.lower), ("upper", problem.upper)):
        put_dataset(parameters, key, values, PER_PARAMETER)
    put_dataset(parameters, "load_masses_kg", problem.masses_kg, "kg")
    put_dataset(parameters, "load_weights", problem.weights, "1")
    _write_history(f, result, len(problem.names), sized.objective[1])
    for name, simulation in zip(SIMULATION_GROUPS, (sized.baseline_simulation, sized.optimised_simulation)):
        if simulation is None:  # it diverged
            continue
        group = f.create_group(name)
        group.attrs["attached_mass_kg"] = float(problem.masses_kg[0])
        write_series(group, simulation)


def _write_history(f, result: OptimizeResult, n_parameters: int, unit: str):
    history = f.create_group("history")
    history.attrs["description"] = "every evaluation in order; run = index into runs/"
    put_dataset(history, "x", result.history_x.reshape(-1, n_parameters), "per parameter", compress=True)
    put_dataset(history, "objective", result.history_f, unit, compress=True)
    put_dataset(history, "run", result.history_run, "1", compress=True)
    runs = f.create_group("runs")
    runs.attrs["description"] = ("stages in order: local Nelder-Mead runs, projection and line batches (MNM), "
                                 "the swarm and its polish (PSO), one BIPOP run with its restarts (CMA-ES)")
    put_dataset(runs, "kind", np.array([r.kind for r in result.runs], dtype=object), "1")
    for key in ("start", "x"):
        data = np.array([getattr(r, key) for r in result.runs], dtype=float).reshape(len(result.runs), n_parameters)
        put_dataset(runs, key, data, "per parameter")
    put_dataset(runs, "objective", np.array([r.fun for r in result.runs], dtype=float), unit)
    for key in ("nfev", "nit", "first_eval"):
        put_dataset(runs, key, np.array([getattr(r, key) for r in result.runs], dtype=int), "1")


def read_optimize_result(f) -> OptimizeResult:
    """The :class:`OptimizeResult` stored in an opened ``optimize.h5``: enough
    to resume the run, to plot its history and to write it again.

    Parameters
    ----------
    f : h5py.File
        The ``optimize.h5`` artefact, open for reading.
    """
    n_parameters = f["parameters/names"].size
    fs = np.asarray(f["history/objective"])
    runs = f["runs"]
    kinds = texts(runs["kind"])
    first_evals = [int(first) for first in np.asarray(runs["first_eval"])] + [fs.size]
    records = [RunRecord(kind=kind, start=np.asarray(runs["start"][i]), x=np.asarray(runs["x"][i]),
                         fun=float(runs["objective"][i]), nit=int(runs["nit"][i]), first_eval=first_evals[i],
                         history=fs[first_evals[i]:first_evals[i + 1]])
               for i, kind in enumerate(kinds)]
    a = f.attrs
    return OptimizeResult(
        x=np.asarray(f["parameters/best"]), fun=float(a["best_objective"]), nfev=int(a["nfev"]),
        nit=int(a["nit"]), success=bool(a["success"]), message=text(a["message"]), method=text(a["method"]),
        runs=records, history_x=np.asarray(f["history/x"]).reshape(-1, n_parameters), history_f=fs,
        history_run=np.asarray(f["history/run"]), incomplete=bool(a["incomplete"]),
        wall_time_s=float(a["wall_time_s"]), ncalls=int(a["ncalls"]))


def read_optimised_spec(f) -> CaseSpec:
    """The case with the optimised circuit, from an opened ``optimize.h5``.

    Parameters
    ----------
    f : h5py.File
        The ``optimize.h5`` artefact, open for reading.

    Raises
    ------
    UserError
        The stored spec no longer validates.
    """
    return read_spec(f, "optimised_spec_yaml")


def read_simulations(f, problem, baseline_x, best_x) -> tuple:
    """The baseline and optimised :class:`~hydrosize.simulation.SimulationResult`
    (None where the group is absent: that simulation diverged), each with
    the spec it ran (the problem's case at that point and the first load).

    Parameters
    ----------
    f : h5py.File
        The ``optimize.h5`` artefact, open for reading.
    problem : ValveSizingProblem
        The objective; its :meth:`~ValveSizingProblem.case_at` gives each run's spec.
    baseline_x, best_x : array_like
        The free parameters (units per parameter, in ``problem.names`` order) of the
        baseline and of the optimised circuit.
    """
    return tuple(SimulationResult(**read_series(f[name]), spec=problem.case_at(x)) if name in f else None
                 for name, x in zip(SIMULATION_GROUPS, (baseline_x, best_x)))


def read_optimization(f, spec) -> ValveSizingResult:
    """The valve-sizing run an ``optimize.h5`` holds (complete or interrupted).

    Parameters
    ----------
    f : h5py.File
        The open, checked artefact.
    spec : CaseSpec
        Its resolved spec.

    Returns
    -------
    ValveSizingResult
    """
    problem = ValveSizingProblem(spec)
    result = read_optimize_result(f)
    baseline_x = np.asarray(f["parameters/baseline"])
    baseline_simulation, optimised_simulation = read_simulations(
        f, problem, baseline_x, np.asarray(f["parameters/optimised"]) if "optimised" in f["parameters"]
        else optimised_x(result, baseline_x))
    return ValveSizingResult(spec=spec, problem=problem, result=result, baseline_x=baseline_x,
                             baseline_objective=float(f.attrs["baseline_objective"]),
                             baseline_simulation=baseline_simulation, optimised_simulation=optimised_simulation,
                             optimised_spec=read_optimised_spec(f))
