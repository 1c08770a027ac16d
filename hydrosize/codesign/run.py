"""The ``codesign`` stage's runner: the co-design and the sequential chain beside it."""
from __future__ import annotations

from hydrosize.specs import as_loaded_case

__all__ = ["run_codesign"]


def run_codesign(case, *, workers=None, progress=None, inputs=None):
    """Co-design a case's valves and scheduled controllers, and run the sequential chain beside it.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        A spec with ``codesign``, ``optimize``, ``identify``, ``qft``, ``closed_loop`` and
        ``verify`` sections.
    workers : int, optional
        Override ``codesign.workers``.
    progress : callable, optional
        ``progress(0, None, detail)`` as each step starts.
    inputs : dict, optional
        ``{"calibrate": path}``: both chains start from the calibrated circuit.

    Returns
    -------
    CodesignResult

    Raises
    ------
    SpecError
        A section the chains need is missing, or one they cannot use: ``identify.measured``,
        ``identify.linearised``, a ``closed_loop`` without its envelope.
    """
    import time

    from hydrosize.codesign.chain import codesign_chain, sequential_chain
    from hydrosize.codesign.result import CodesignResult
    from hydrosize.optimize import with_upstream_circuit
    from hydrosize.optimize.problem import OBJECTIVES
    from hydrosize.specs import LoadedCase

    started = time.perf_counter()
    case = as_loaded_case(case)
    for section in ("codesign", "optimize", "identify", "qft", "closed_loop", "verify"):
        case.section(section, "codesign", "docs/codesign.md")
    _check(case)
    case = with_upstream_circuit(case, inputs)
    if workers is not None:
        data = case.spec.model_dump(mode="json")
        data["codesign"]["workers"] = workers
        case = LoadedCase(type(case.spec).model_validate(data), case.path)
    sequential = sequential_chain(case, progress) if case.spec.codesign.sequential else None
    chains = [codesign_chain(case, progress, start=sequential)]
    chains += [sequential] if sequential is not None else []
    label, unit = OBJECTIVES["closed_loop"][:2]
    return CodesignResult(chains, label, unit, time.perf_counter() - started, case.spec)


def _check(case):
    """What would stop the chains after minutes of work, said before any."""
    from hydrosize.errors import SpecError

    where = case.path or case.name
    identify, loop = case.spec.identify, case.spec.closed_loop
    if identify.measured is not None:
        raise SpecError(f"{where}: identify.measured: codesign identifies each circuit it sizes, on the model; "
                        f"measured records are of one rig's valves. Leave measured out (docs/codesign.md)")
    if identify.linearised:
        raise SpecError(f"{where}: identify.linearised: the sequential chain is the thesis's, on chirp experiments; "
                        f"codesign makes the linearised families itself (codesign.mean_speed_m_s). Leave it out")
    if loop.tracking_lower is None or loop.tracking_upper is None:
        raise SpecError(f"{where}: closed_loop.tracking_lower and tracking_upper are the envelope both chains are "
                        f"judged against; give both (the defaults are eqs. 6.16-6.17)")
