"""What a stage package declares: its registry entry (:class:`Stage`).

Each stage package has a ``stage.py`` whose ``STAGE`` is its entry; the registry
(:mod:`hydrosize.stages`) collects them. Runners, result types and the other
references are ``module:attribute`` names, loaded on use, so collecting the
registry imports no stage's code.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field

__all__ = ["CIRCUIT_SECTIONS", "Stage", "attribute"]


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
    order : float
        Its place in the chain: the registry lists the stages by it (upstream first).
    preflight : str or None
        ``module:function(case) -> list of PlannedRun``: the simulations it makes, sized by
        the spec, for the memory check before a run (:mod:`hydrosize.preflight`); None: none.
    section_type : str or None
        ``module:Class`` of its spec section, for a stage whose section the case spec does
        not have yet: the registry adds it (``Optional``, default None). None: the case spec
        declares it (the built-in stages).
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
    order: float = 0.0
    preflight: str | None = None
    section_type: str | None = None

    def reads_of(self, spec) -> tuple:
        """The sections this stage's result depends on for ``spec``: :attr:`reads`, and those of
        :attr:`reads_when` whose condition holds.

        Parameters
        ----------
        spec : CaseSpec
            The case whose fields decide the conditions (a condition on a section the spec
            does not give does not hold).
        """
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

    @property
    def exports(self) -> dict:
        """Its runner's and its result type's names -> their modules (``hydrosize`` exports them)."""
        return dict(path.split(":")[::-1] for path in (self.runner, self.result))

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
    """The object a ``module:attribute`` path names (imported on use).

    Parameters
    ----------
    path : str
        ``module:attribute`` (``hydrosize.preflight:signal_runs``).
    """
    module, _, name = path.partition(":")
    return getattr(importlib.import_module(module), name)
