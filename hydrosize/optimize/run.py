"""Run a case's ``optimize`` section (:func:`size_valves`), pick up an
interrupted run (:func:`resumable_run`), and hand the optimised circuit to
the stages downstream (:func:`with_optimised_circuit`).

>>> from hydrosize.specs import load_case
>>> from hydrosize.optimize import size_valves
>>> sized = size_valves(load_case("configs/pocv_pilot_ratio.yaml"))   # doctest: +SKIP
>>> sized.best_parameters                                             # doctest: +SKIP
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional


from hydrosize.artefacts import open_artefact, text
from hydrosize.errors import SimulationDiverged, UserError
from hydrosize.optimize.artefact import read_optimize_result
from hydrosize.optimize.core import OptimizeResult, minimize
from hydrosize.optimize.problem import ValveSizingProblem, problem_type_of
from hydrosize.optimize.result import ValveSizingResult, optimised_x
from hydrosize.specs import CaseSpec, LoadedCase, as_loaded_case, parse_yaml_text

__all__ = ["resumable_run", "size_valves", "with_optimised_circuit", "with_upstream_circuit"]


def size_valves(case, *, workers: Optional[int] = None, progress=None, inputs=None,
                resume: Optional[OptimizeResult] = None, problem_type=None) -> ValveSizingResult:
    """Size the valves: minimise a case's objective over its free circuit parameters.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        A case with an ``optimize`` section (a :class:`LoadedCase` also gives
        the folder that relative paths in the spec are taken from).
    workers : int, optional
        Processes for batches of evaluations (-1: every core); default the
        section's ``workers``. The result does not depend on it.
    progress : callable, optional
        ``progress(done, total, detail)``: evaluations made, the budget
        (``max_evals``, or None) and what is going on. First, with
        ``done == 0``, once the baseline is evaluated (its RMS jerk in the
        detail); then after every batch (the best objective and the stage).
    inputs : dict, optional
        ``{"calibrate": path}``: a ``calibrate.h5`` whose calibrated circuit
        the search starts from and simulates.
    resume : OptimizeResult, optional
        An interrupted run of the same case (:func:`resumable_run`): its
        evaluations are replayed, not recomputed.
    problem_type : type, optional
        The objective, ``problem_type(spec, base_dir)`` with the interface of
        :class:`ValveSizingProblem`; default the ``optimize.objective``'s
        (:data:`~hydrosize.optimize.problem.PROBLEM_TYPES`: the RMS jerk, or
        :class:`hydrosize.codesign.ClosedLoopSizingProblem` for the closed loop).

    Returns
    -------
    ValveSizingResult
        An interrupted run (Ctrl-C,
        :func:`hydrosize.optimize.evaluator.request_stop`) comes back with
        ``result.incomplete`` set and the best point so far.

    Raises
    ------
    SpecError
        The case has no ``optimize`` section, or (``objective: closed_loop``) no
        ``closed_loop`` section with a controller.
    """
    case = with_upstream_circuit(case, inputs)
    settings = case.section("optimize", "optimize", "docs/optimize.md")
    spec = case.spec
    problem_type = problem_type or problem_type_of(settings.objective)
    problem = problem_type(spec, case.base_dir)
    unit = problem.objective_unit
    baseline_x = problem.baseline()
    baseline_objective = problem(baseline_x)
    report = None
    if progress is not None:
        progress(0, settings.max_evals,
                 f"optimizing {len(problem.names)} parameters of {case.name} by {settings.method} "
                 f"from a baseline {problem.objective_label} of {baseline_objective:.5g} {unit}"
                 + (f", resuming after {resume.nfev} evaluations" if resume is not None else ""))

        def report(nfev, best, stage_index):
            progress(nfev, settings.max_evals, f"best {best:.5g} {unit}, stage {stage_index + 1}")
    result = minimize(problem, problem.bounds, method=settings.method, seed=settings.seed,
                      max_evals=settings.max_evals, workers=settings.workers if workers is None else workers,
                      target=settings.target_rms_jerk_m_s3, resume=resume, progress=report,
                      **_method_options(settings, len(problem.names), baseline_x))
    best = optimised_x(result, baseline_x, baseline_objective, problem.lower, problem.upper)
    optimised_spec = problem.spec_at(best).model_copy(update={"name": f"{case.name}_optimised"})
    return ValveSizingResult(
        spec=spec, problem=problem, result=result, baseline_x=baseline_x, baseline_objective=baseline_objective,
        baseline_simulation=_simulate_or_none(problem, baseline_x),
        optimised_simulation=_simulate_or_none(problem, best),
        optimised_spec=CaseSpec.model_validate(optimised_spec.model_dump()))


def _method_options(settings, n_parameters: int, baseline_x) -> dict:
    """The method's keyword arguments to :func:`minimize` from the section."""
    if settings.method == "mnm":
        options = settings.mnm.model_dump()
        options["fatol"] = options.pop("fatol_m_s3")
        options["start"] = baseline_x if options["start"] == "baseline" else None
        if options["adaptive"] is None:
            options["adaptive"] = n_parameters >= 5
        return options
    return getattr(settings, settings.method).model_dump()  # the method's own section (METHOD_OPTIONS)


def _simulate_or_none(problem, x):
    # A circuit that diverges (a baseline outside the stable region) has no
    # simulation to keep; its objective is already inf.
    try:
        return problem.simulate_at(x)
    except SimulationDiverged:
        return None


def resumable_run(path, spec: CaseSpec) -> OptimizeResult:
    """The interrupted run stored at ``path``, checked to be ``spec``'s.

    Parameters
    ----------
    path : path-like
        An ``optimize.h5``.
    spec : CaseSpec
        The case about to run; it must equal the stored one except
        ``optimize.workers`` (which does not change the answer).

    Returns
    -------
    OptimizeResult
        To pass as ``size_valves(..., resume=)``.

    Raises
    ------
    UserError
        No such artefact, another kind, a different spec, or a complete run.
    """
    path = Path(path)
    ValveSizingResult.read(path)          # the kind's whole checks first: a damaged artefact is refused
    with open_artefact(path, ValveSizingResult.KIND) as f:
        stored = parse_yaml_text(text(f.attrs["spec_yaml"]), f"{path} (spec_yaml)")
        previous = read_optimize_result(f)
    current = spec.model_dump(mode="json")
    for data in (stored, current):
        (data.get("optimize") or {}).pop("workers", None)
    if stored != current:
        raise UserError(f"{path}: was written for a different spec; --resume needs the same case and "
                        f"optimize settings (only optimize.workers may change)")
    if not previous.incomplete:
        raise UserError(f"{path}: the run it holds is complete; nothing to resume")
    return previous


def with_upstream_circuit(case, inputs=None) -> LoadedCase:
    """The case on the circuit its upstream artefacts give: the calibrated one
    (``inputs["calibrate"]``), then the optimised one (``inputs["optimize"]``,
    which holds the circuit it was sized on, calibrated or not).

    Parameters
    ----------
    case : LoadedCase or CaseSpec
    inputs : dict of str -> path-like or result, optional
        A stage's inputs (artefacts, or results in memory); other keys are left to the stage.

    Returns
    -------
    LoadedCase
    """
    from hydrosize.calibrate import with_calibrated_circuit

    case = as_loaded_case(case)
    inputs = inputs or {}
    if inputs.get("calibrate") is not None:
        case = with_calibrated_circuit(case, inputs["calibrate"])
    if inputs.get("optimize") is not None:
        case = with_optimised_circuit(case, inputs["optimize"])
    return case


def with_optimised_circuit(case, optimize_h5) -> LoadedCase:
    """The case with the circuit a valve-sizing run found.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        The case; its other sections are kept.
    optimize_h5 : path-like or ValveSizingResult
        A complete run's ``optimize.h5``, or the run in memory (a chain's); its optimised
        spec gives the circuit.

    Returns
    -------
    LoadedCase
        The same ``path`` as ``case`` (relative paths resolve as before).

    Raises
    ------
    UserError
        No such artefact, another kind, an interrupted run, or a circuit
        the rest of the case does not validate with.
    """
    case = as_loaded_case(case)
    if isinstance(optimize_h5, ValveSizingResult):
        source, sized = f"the valve sizing of {optimize_h5.spec.name or 'the case'}", optimize_h5
    else:   # read whole, so a damaged artefact is refused, not used for the one spec it holds
        source, sized = str(optimize_h5), ValveSizingResult.read(optimize_h5)
    interrupted, optimised = sized.incomplete, sized.optimised_spec
    if interrupted:
        raise UserError(f"{source}: the run it holds was interrupted; finish it first (hydrosize optimize --resume)")
    if optimised.circuit.configuration != case.spec.circuit.configuration:
        raise UserError(f"{source}: it sized a configuration {optimised.circuit.configuration} circuit, and "
                        f"{case.path or case.name} is configuration {case.spec.circuit.configuration}; give the "
                        f"optimize.h5 of this circuit")
    names = [p.name for p in optimised.optimize.free_parameters(optimised)]
    return case.with_model_of(optimised, names, f"{case.path or case.name} with the optimised circuit of {source}")
