"""The ``qft-design`` stage: a case's ``qft`` section designed (or analysed)
on its plant family.

>>> from hydrosize import load_case
>>> from hydrosize.qft import design_qft
>>> result = design_qft(load_case("configs/qft_table61_published.yaml"))
>>> result.analysis.row("robust_stability").met
True
"""
from __future__ import annotations

from hydrosize.qft.design import build_box, build_families, design_and_analyse
from hydrosize.qft.result import QftResult
from hydrosize.specs import as_loaded_case

__all__ = ["design_qft"]


def design_qft(case, *, workers=None, progress=None, inputs=None, warm_start=None) -> QftResult:
    """Design or analyse a QFT controller and prefilter for a case.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        The validated spec (a :class:`~hydrosize.specs.LoadedCase` also gives
        the folder ``qft.family_from`` is relative to; for a bare spec, the
        working folder).
    workers : int, optional
        Processes for the automatic design's starts (default: as many as the
        starts and the cores allow; the result does not depend on it).
    progress : callable, optional
        ``progress(done, total, detail)``: once with ``done == 0`` announcing
        the work, then after each step of the design.
    inputs : dict of str -> path or result, optional
        ``inputs["identify"]``: an ``identify.h5``, or an
        :class:`~hydrosize.identify.IdentificationResult` in memory, whose unflagged
        plants are the family, replacing the section's ``family``/``family_from``.
    warm_start : QftResult or (Zpk, Zpk), optional
        A design (or its controller and prefilter) for a nearby case (a co-design's previous candidate): the automatic
        searches of the same structure start from its controller and prefilter
        (:func:`~hydrosize.qft.loopshaping.auto_design`), the whole search only if that
        fails the check. The verdict is certified as ever.

    Returns
    -------
    QftResult
        With ``spec`` the case's resolved spec.

    Raises
    ------
    SpecError
        The spec has no ``qft`` section.
    UserError
        The family's artefact cannot be read, an frd family does not cover the
        frequencies needed or cannot take the automatic search, or a prewarp
        frequency is not below Nyquist.
    """
    loaded = as_loaded_case(case)
    qft = loaded.section("qft", "qft-design", "docs/qft.md")
    from hydrosize.executors import max_workers

    identified = (inputs or {}).get("identify")
    design_family, analysis_family = build_families(qft, loaded.base_dir, identified)
    box = build_box(qft, identified)
    workers = max_workers() if workers is None else (max_workers() if workers == -1 else workers)
    if warm_start is not None and not isinstance(warm_start, tuple):
        warm_start = (warm_start.controller, warm_start.prefilter)
    return design_and_analyse(loaded.spec, design_family, analysis_family, progress, box=box, workers=workers,
                              warm_start=warm_start)
