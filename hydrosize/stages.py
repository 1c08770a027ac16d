"""The stage registry: every stage of a case, declared once.

The command line, the pipeline, sweeps and the report iterate :data:`STAGES`;
adding a stage is its own package plus one entry here. Runners and result
types are named by import path and loaded on use, so the command line starts
without importing numba or h5py.

Every runner has the one shape ``run(case, *, workers=None, progress=None,
inputs=None) -> <Stage>Result``: ``case`` a :class:`~hydrosize.specs.LoadedCase`
or a :class:`~hydrosize.specs.CaseSpec`; ``progress(done, total, detail)``;
``inputs`` maps an upstream stage's name to its artefact (the pipeline passes
them, the command line where an option names one).
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass

# The sections a simulation of the case reads.
CIRCUIT_SECTIONS = ("circuit", "load", "initial", "solver", "metrics")


@dataclass(frozen=True)
class Stage:
    """One stage of a case.

    Attributes
    ----------
    name : str
        Command and pipeline name (``qft-design``).
    section : str or None
        The spec section it needs (``qft``); None: it needs none.
    runner, result : str
        ``module:attribute`` of its run function and its result type.
    artefact : str
        File name of its artefact in the case's folder.
    kind : str
        The artefact's ``kind`` attribute.
    inputs : tuple of str
        Upstream stages whose artefacts it takes in the pipeline.
    reads : tuple of str
        The spec sections its result depends on (the pipeline's staleness).
    docs : str
        Its user guide.
    help : str
        One line: what it does (command help and the README's table).
    in_pipeline : bool
        Part of ``hydrosize pipeline``'s chain.
    """

    name: str
    section: str | None
    runner: str
    result: str
    artefact: str
    kind: str
    inputs: tuple
    reads: tuple
    docs: str
    help: str
    in_pipeline: bool = True

    def run_function(self):
        """The stage's run function."""
        return _attribute(self.runner)

    def result_type(self):
        """The stage's result class (``read(path)`` gives one back)."""
        return _attribute(self.result)

    @property
    def simulates(self) -> bool:
        """True if the stage runs the nonlinear circuit (it reads the circuit sections)."""
        return "circuit" in self.reads


def _attribute(path: str):
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


STAGES = (
    Stage("simulate", None, "hydrosize.simulation:simulate", "hydrosize.simulation:SimulationResult",
          "sim.h5", "simulation", (), CIRCUIT_SECTIONS + ("signal",), "docs/simulate.md",
          "Simulate a case on the nonlinear circuit and write a simulation artefact.", in_pipeline=False),
    Stage("optimize", "optimize", "hydrosize.optimize:size_valves", "hydrosize.optimize:ValveSizingResult",
          "optimize.h5", "optimization", (), CIRCUIT_SECTIONS + ("signal", "optimize"), "docs/optimize.md",
          "Size the valves: minimise RMS jerk over free circuit parameters by MNM, PSO or CMA-ES."),
    Stage("identify", "identify", "hydrosize.identify:identify", "hydrosize.identify:IdentificationResult",
          "identify.h5", "identification", ("optimize",), CIRCUIT_SECTIONS + ("identify",), "docs/identify.md",
          "Identify the plant family: chirp experiments, frequency responses with coherence, "
          "transfer-function fits."),
    Stage("qft-design", "qft", "hydrosize.qft:design_qft", "hydrosize.qft:QftResult",
          "qft.h5", "qft_design", ("identify",), ("qft",), "docs/qft.md",
          "Design or analyse a QFT controller and prefilter for a plant family."),
    Stage("closed-loop", "closed_loop", "hydrosize.closedloop:run_closed_loop",
          "hydrosize.closedloop:ClosedLoopResult", "closed_loop.h5", "closed_loop", ("optimize", "qft-design"),
          CIRCUIT_SECTIONS + ("closed_loop",), "docs/closed-loop.md",
          "Run the sampled controller and prefilter on the nonlinear circuit over reference steps and loads."),
)

BY_NAME = {stage.name: stage for stage in STAGES}
PIPELINE = tuple(stage for stage in STAGES if stage.in_pipeline)


def stage(name: str) -> Stage:
    """The stage called ``name``.

    Raises
    ------
    UserError
        No stage has that name; the message lists them.
    """
    from hydrosize.errors import UserError

    if name not in BY_NAME:
        raise UserError(f"unknown stage {name!r}; stages: {', '.join(BY_NAME)}")
    return BY_NAME[name]


def section_of(stage_: Stage, case):
    """The stage's section of a :class:`~hydrosize.specs.LoadedCase` (the one
    missing-section check of every stage); None for a stage that needs none."""
    if stage_.section is None:
        return None
    return case.section(stage_.section, stage_.name, stage_.docs)
