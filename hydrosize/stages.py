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
from dataclasses import dataclass, field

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
    title : str
        Its heading in ``report.md``.
    help : str
        One line: what it does (command help and the README's table).
    in_pipeline : bool
        Part of ``hydrosize pipeline``'s chain.
    resume : str or None
        ``module:function(path, spec)`` that checks and loads an interrupted
        run to carry on (``--resume``); None: the stage cannot resume.
    stop : str or None
        ``module:function()`` that asks a running stage to finish the work in
        hand and return what it has (Ctrl-C, SIGTERM); None: it stops at once.
    own_inputs : dict
        Upstream stage -> the fields of this stage's section that give their
        own instead: where one is set, the pipeline does not pass that input
        (``section.field`` names a field of another section).
    parallel : bool
        Its work spreads over worker processes (``--workers``).
    reads_when : dict
        Sections it also reads where a field of the spec has a value:
        ``{section: ("section.field", value)}`` (optimize reads ``closed_loop``
        only for ``objective: closed_loop``); see :meth:`reads_of`.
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
    title: str
    help: str
    in_pipeline: bool = True
    resume: str | None = None
    stop: str | None = None
    own_inputs: dict = field(default_factory=dict)
    parallel: bool = True
    reads_when: dict = field(default_factory=dict)

    def reads_of(self, spec) -> tuple:
        """The sections this stage's result depends on for ``spec``: :attr:`reads`, and those of
        :attr:`reads_when` whose condition holds."""
        from hydrosize.specs.params import PathError, value_at

        extra = []
        for section, (path, value) in self.reads_when.items():
            try:
                current = value_at(spec, path)
            except PathError:  # the section is not given: its field has no value
                continue
            if current == value:
                extra.append(section)
        return self.reads + tuple(extra)

    def run_function(self):
        """The stage's run function."""
        return attribute(self.runner)

    def result_type(self):
        """The stage's result class (``read(path)`` gives one back)."""
        return attribute(self.result)

    @property
    def simulates(self) -> bool:
        """True if the stage runs the nonlinear circuit (it reads the circuit sections)."""
        return "circuit" in self.reads


def attribute(path: str):
    """The object a ``module:attribute`` path names (imported on use)."""
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)


STAGES = (
    Stage(name="simulate", section=None, runner="hydrosize.simulation:simulate",
          result="hydrosize.simulation:SimulationResult", artefact="sim.h5", kind="simulation", inputs=(),
          reads=CIRCUIT_SECTIONS + ("signal",), docs="docs/simulate.md", title="Simulation",
          help="Simulate a case on the nonlinear circuit and write a simulation artefact.", in_pipeline=False,
          parallel=False),
    Stage(name="calibrate", section="calibrate", runner="hydrosize.calibrate:calibrate",
          result="hydrosize.calibrate:CalibrationResult", artefact="calibrate.h5", kind="calibration", inputs=(),
          reads=CIRCUIT_SECTIONS + ("calibrate",), docs="docs/calibrate.md", title="Calibration",
          help="Calibrate the circuit: fit unknown physical parameters to rig records by weighted least squares, "
               "with 95 % intervals, correlations and identifiability flags; writes calibrate.h5 and "
               "calibrated.yaml."),
    Stage(name="optimize", section="optimize", runner="hydrosize.optimize:size_valves",
          result="hydrosize.optimize:ValveSizingResult", artefact="optimize.h5", kind="optimization",
          inputs=("calibrate",),
          reads=CIRCUIT_SECTIONS + ("signal", "optimize"), reads_when={"closed_loop": ("optimize.objective", "closed_loop")},
          docs="docs/optimize.md", title="Valve sizing (optimize)",
          help="Size the valves: minimise RMS jerk (or, objective: closed_loop, the closed loop's metrics) over free "
               "circuit parameters by MNM, PSO or CMA-ES; writes "
               "optimize.h5 and optimised.yaml. Ctrl-C or SIGTERM saves the best so far; --resume carries on.",
          resume="hydrosize.optimize:resumable_run", stop="hydrosize.optimize.evaluator:request_stop"),
    Stage(name="identify", section="identify", runner="hydrosize.identify:identify",
          result="hydrosize.identify:IdentificationResult", artefact="identify.h5", kind="identification",
          inputs=("calibrate", "optimize"), reads=CIRCUIT_SECTIONS + ("identify",), docs="docs/identify.md",
          title="Identification",
          help="Identify the plant family: chirp experiments (model grid or rig records), frequency responses "
               "with coherence, transfer-function fits, time-domain checks."),
    Stage(name="qft-design", section="qft", runner="hydrosize.qft:design_qft", result="hydrosize.qft:QftResult",
          artefact="qft.h5", kind="qft_design", inputs=("identify",), reads=("qft",), docs="docs/qft.md",
          title="QFT design", help="Design or analyse a QFT controller and prefilter for a plant family.",
          parallel=False),
    Stage(name="closed-loop", section="closed_loop", runner="hydrosize.closedloop:run_closed_loop",
          result="hydrosize.closedloop:ClosedLoopResult", artefact="closed_loop.h5", kind="closed_loop",
          inputs=("calibrate", "optimize", "qft-design"), reads=CIRCUIT_SECTIONS + ("closed_loop",),
          docs="docs/closed-loop.md",
          title="Closed loop",
          help="Run the sampled controller and prefilter on the nonlinear circuit: every reference step at every "
               "load, with step-response metrics.",
          own_inputs={"qft-design": ("controller", "prefilter", "qft_artefact")}),
    Stage(name="verify", section="verify", runner="hydrosize.verify:verify",
          result="hydrosize.verify:VerificationResult", artefact="verify.h5", kind="verification",
          inputs=("calibrate", "optimize", "qft-design"), reads=CIRCUIT_SECTIONS + ("closed_loop", "verify"),
          docs="docs/verify.md", title="Verification over the operating map",
          help="Run the closed loop over loads x reference speeds x directions and pass or fail each point "
               "against the T_L/T_U envelope; exits 1 if any point fails.",
          own_inputs={"qft-design": ("closed_loop.controller", "closed_loop.prefilter", "closed_loop.qft_artefact")}),
    Stage(name="codesign", section="codesign", runner="hydrosize.codesign:codesign",
          result="hydrosize.codesign:CodesignResult", artefact="codesign.h5", kind="codesign", inputs=("calibrate",),
          reads=CIRCUIT_SECTIONS + ("signal", "optimize", "identify", "qft", "closed_loop", "verify", "codesign"),
          docs="docs/codesign.md", title="Co-design against the sequential chain",
          help="Design the valves and a controller per direction together (closed-loop sizing alternated with QFT "
               "designs on the linearised circuit) and run the sequential thesis chain beside it; both on the verify "
               "grid, point by point; exits 1 where the co-design is worse or leaves the envelope."),
)

BY_NAME = {stage.name: stage for stage in STAGES}
PIPELINE = tuple(stage for stage in STAGES if stage.in_pipeline)


def stage(name: str, option: str = "stage") -> Stage:
    """The stage called ``name``.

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
    missing-section check of every stage); None for a stage that needs none."""
    if stage_.section is None:
        return None
    return case.section(stage_.section, stage_.name, stage_.docs)
