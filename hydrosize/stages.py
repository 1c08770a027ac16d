"""The stage registry: every stage of a case, collected from the stage packages.

Each stage package declares its entry (:class:`~hydrosize.entries.Stage`) as
``STAGE`` in its ``stage.py``; :func:`collect` finds them, in chain order. The
command line, the pipeline, sweeps, the report and the preflight checks iterate
:data:`STAGES`: adding a stage is its own package with its entry, nothing else (a
stage whose section the case spec lacks declares its ``section_type``, and the
registry adds the section). Runners and result types are named by import path and
loaded on use, so the command line starts without importing numba or h5py.

Every runner has the one shape ``run(case, *, workers=None, progress=None,
inputs=None) -> <Stage>Result``: ``case`` a :class:`~hydrosize.specs.LoadedCase`
or a :class:`~hydrosize.specs.CaseSpec`; ``progress(done, total, detail)``;
``inputs`` maps an upstream stage's name to its artefact or its result (the
pipeline passes artefacts, the command line where an option names one).
"""
from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

from hydrosize.entries import CIRCUIT_SECTIONS, Stage, attribute

__all__ = ["BY_NAME", "CIRCUIT_SECTIONS", "PIPELINE", "STAGES", "Stage", "attribute", "collect", "exports",
           "section_of", "stage"]


def collect(packages=None) -> tuple:
    """Every stage entry of the stage packages, in chain order (:attr:`Stage.order`).

    Parameters
    ----------
    packages : list of str, optional
        The packages searched (default ``hydrosize``): each subpackage with a ``stage.py``
        is a stage package.

    Returns
    -------
    tuple of Stage

    Raises
    ------
    ValueError
        Two entries with one name, or an input that names no stage.
    """
    found = []
    for package in packages or ["hydrosize"]:
        module = importlib.import_module(package)
        for info in pkgutil.iter_modules(module.__path__):
            if info.ispkg and (Path(info.module_finder.path) / info.name / "stage.py").is_file():
                found.append(importlib.import_module(f"{package}.{info.name}.stage").STAGE)
    found.sort(key=lambda s: (s.order, s.name))
    names = [s.name for s in found]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"stage entries: {', '.join(twice)} declared twice")
    for s in found:
        unknown = [name for name in s.inputs if name not in names]
        if unknown:
            raise ValueError(f"stage {s.name}: input {unknown[0]!r} names no stage (stages: {', '.join(names)})")
        if s.section_type is not None:
            from hydrosize.specs.case import add_section

            add_section(s.section, attribute(s.section_type), f"{s.title} (hydrosize {s.name}, {s.docs}).")
    return tuple(found)


STAGES = collect()

BY_NAME = {stage.name: stage for stage in STAGES}
PIPELINE = tuple(stage for stage in STAGES if stage.in_pipeline)


def exports() -> dict:
    """Every stage's runner and result type -> its module: what ``hydrosize`` exports
    (``hydrosize.verify_design``, ``hydrosize.QftResult``).

    Returns
    -------
    dict of str -> str
    """
    return {name: module for entry in STAGES for name, module in entry.exports.items()}


def stage(name: str, option: str = "stage") -> Stage:
    """The stage called ``name``.

    Parameters
    ----------
    name : str
        The stage's name (``qft-design``).
    option : str, optional
        Where the name came from (``--stage``), for the message; default ``"stage"``.

    Raises
    ------
    UserError
        No stage has that name; the message names the ``option`` it came from and lists the stages.
    """
    from hydrosize.errors import UserError

    if name not in BY_NAME:
        raise UserError(f"{option} {name!r}: one of {', '.join(BY_NAME)}")
    return BY_NAME[name]


def section_of(stage_: Stage, case):
    """The stage's section of a :class:`~hydrosize.specs.LoadedCase` (the one
    missing-section check of every stage); None for a stage that needs none.

    Parameters
    ----------
    stage_ : Stage
        The stage's registry entry.
    case : LoadedCase
        The case.

    Raises
    ------
    SpecError
        The case has no such section; the message names the file and the stage's user guide.
    """
    if stage_.section is None:
        return None
    return case.section(stage_.section, stage_.name, stage_.docs)
