"""Run a case's ``verify`` grid: every load x speed x direction a closed-loop step
run with the case's ``closed_loop`` settings (:func:`hydrosize.closedloop.run_closed_loop`).

>>> from hydrosize import load_case
>>> from hydrosize.specs import CaseSpec
>>> from hydrosize.verify import verify_design
>>> case = load_case("configs/cbv_closed_loop.yaml")
>>> data = case.spec.model_dump(mode="json")
>>> data["verify"] = {"loads_kg": [245], "speeds_m_s": [0.03], "directions": ["retraction"]}
>>> result = verify_design(CaseSpec.model_validate(data), workers=1)
>>> result.passed.shape, [run.name for run in result.closed_loop.runs]
((1, 1, 1), ['245kg_-0.03m_s'])
"""
from __future__ import annotations

from hydrosize.closedloop.run import run_closed_loop
from hydrosize.errors import SpecError
from hydrosize.specs import LoadedCase, as_loaded_case
from hydrosize.verify.result import VerificationResult

__all__ = ["verify_design"]


def verify_design(case, *, workers=None, progress=None, inputs=None, executor=None) -> VerificationResult:
    """Run the ``verify`` grid of a case.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        A spec with a ``verify`` section and a ``closed_loop`` section (its controller,
        prefilter, envelope and sampling; its own loads and references are not used).
    workers : int, optional
        Override the section's ``workers``.
    progress : callable, optional
        ``progress(done, total, detail)`` as runs finish.
    inputs : dict of str to path-like, optional
        As :func:`~hydrosize.closedloop.run_closed_loop`: ``calibrate``, ``optimize``,
        ``qft-design`` artefacts.
    executor : executor, optional
        Use this executor (e.g. a Dask one) instead of local processes.

    Returns
    -------
    VerificationResult

    Raises
    ------
    SpecError
        No ``verify`` or no ``closed_loop`` section, or no envelope (``tracking_lower``/``tracking_upper``).
    UserError
        As :func:`~hydrosize.closedloop.run_closed_loop` (no controller, an unreadable input).
    """
    case = as_loaded_case(case)
    grid = case.section("verify", "verify", "docs/verify.md")
    loop = case.section("closed_loop", "verify", "docs/verify.md")
    if loop.tracking_lower is None or loop.tracking_upper is None:
        raise SpecError(f"{case.path or case.name}: closed_loop.tracking_lower and tracking_upper are the envelope "
                        f"verify passes each point against; give both (the defaults are eqs. 6.16-6.17)")
    # The grid replaces the section's own loads and steps; everything else about the loop stays.
    data = case.spec.model_dump(mode="json")
    data["closed_loop"]["loads_kg"] = list(grid.loads_kg)
    data["closed_loop"]["references_m_s"] = grid.references_m_s()
    data["closed_loop"]["workers"] = grid.workers if workers is None else workers
    spec = type(case.spec).model_validate(data)
    result = run_closed_loop(LoadedCase(spec, case.path), workers=workers, progress=progress, inputs=inputs,
                             executor=executor)
    return VerificationResult(closed_loop=result, loads_kg=list(grid.loads_kg), speeds_m_s=list(grid.speeds_m_s),
                              directions=list(grid.directions), settling_band=loop.settling_band,
                              spec=result.spec)
