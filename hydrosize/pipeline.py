"""The whole chain on one case, rerun incrementally.

``optimize → identify → qft-design → closed-loop``, every artefact in
``runs/<case>/``. Identification and the closed loop run on the optimised
circuit (``optimised.yaml``) when the case has an ``optimize`` section. Each stage depends on some sections of the case spec and
on the artefacts of the stages before it; its artefact records the SHA-256
of both (root attributes ``pipeline_sections_sha256`` and
``pipeline_inputs``). A stage whose recorded hashes match is skipped, so a
second run does nothing and editing one section reruns only the stages
that read it and the ones after them.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from hydrosize.errors import UserError
from hydrosize.specs import CaseSpec, LoadedCase

# The spec sections each stage reads (besides its inputs' artefacts).
STAGE_SECTIONS = {
    "optimize": ("circuit", "load", "initial", "signal", "solver", "metrics", "optimize"),
    "identify": ("circuit", "load", "initial", "solver", "metrics", "identify"),
    "qft-design": ("qft",),
    "closed-loop": ("circuit", "load", "initial", "solver", "metrics", "closed_loop"),
}
ARTEFACTS = {"optimize": "optimize.h5", "identify": "identify.h5", "qft-design": "qft.h5",
             "closed-loop": "closed_loop.h5"}
ORDER = ("optimize", "identify", "qft-design", "closed-loop")
SECTION = {"optimize": "optimize", "identify": "identify", "qft-design": "qft", "closed-loop": "closed_loop"}


def sections_sha256(spec: CaseSpec, sections) -> str:
    """SHA-256 of the named sections of the resolved spec."""
    data = spec.model_dump(mode="json")
    chosen = {name: data.get(name) for name in sections}
    return hashlib.sha256(json.dumps(chosen, sort_keys=True).encode()).hexdigest()


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def recorded(path):
    """The ``(sections_sha256, inputs)`` an artefact recorded, or None."""
    import h5py
    path = Path(path)
    if not path.is_file():
        return None
    try:
        with h5py.File(path, "r") as f:
            if "pipeline_sections_sha256" not in f.attrs or f.attrs.get("incomplete", False):
                return None
            return str(f.attrs["pipeline_sections_sha256"]), json.loads(str(f.attrs["pipeline_inputs"]))
    except OSError:
        return None


def stamp(sections_hash: str, inputs: dict) -> dict:
    """The root attributes that record the hashes a stage ran with."""
    return {"pipeline_sections_sha256": sections_hash, "pipeline_inputs": json.dumps(inputs, sort_keys=True)}


@dataclass
class StageOutcome:
    """One stage of a pipeline run: ``ran`` or ``skipped`` (up to date)."""

    stage: str
    action: str
    artefact: Path
    detail: str = ""


@dataclass
class PipelineResult:
    """What a pipeline run did, stage by stage."""

    case: str
    outcomes: list = field(default_factory=list)

    @property
    def ran(self) -> list:
        """The stages that ran (not up to date)."""
        return [o.stage for o in self.outcomes if o.action == "ran"]


def _optimised_case(spec: CaseSpec, folder: Path) -> CaseSpec:
    """The case with the optimised circuit, if the case has an optimize stage
    (a leftover optimised.yaml of an earlier spec is not used)."""
    optimised = folder / "optimised.yaml"
    if spec.optimize is None or not optimised.is_file():
        return spec
    from hydrosize.specs import load_case
    return spec.model_copy(update={"circuit": load_case(optimised).spec.circuit})


def _run_optimize(case: LoadedCase, folder: Path, attrs: dict, plot: bool):
    from hydrosize.artefacts import atomic_path, write_optimization
    from hydrosize.optimize.sizing import size_valves
    sized = size_valves(case)
    if sized.result.incomplete:
        raise KeyboardInterrupt
    # optimised.yaml first: the stamped optimize.h5 must never stand beside a missing or old one.
    with atomic_path(folder / "optimised.yaml") as tmp:
        tmp.write_text(sized.optimised_spec.to_yaml())
    path = write_optimization(folder / "optimize.h5", sized, case.spec.to_yaml(), attrs)
    if plot:
        from hydrosize.plots import plot_optimization
        plot_optimization(path, path.with_suffix(""))
    return path, f"RMS jerk {sized.baseline_objective:.4g} -> {sized.result.fun:.4g} m/s^3"


def _run_qft(case: LoadedCase, folder: Path, attrs: dict, plot: bool):
    from hydrosize.qft.artefact import write_qft
    from hydrosize.qft.design import run_qft
    qft = case.spec.qft
    if case.spec.identify is not None and (folder / "identify.h5").is_file():
        # The pipeline's own identification is the family.
        qft = qft.model_copy(update={"family": None, "family_from": str((folder / "identify.h5").resolve())})
    result = run_qft(qft, case.base_dir)
    path = write_qft(folder / "qft.h5", result, case.spec.to_yaml(), attrs)
    if plot:
        from hydrosize.qft.plots import plot_qft
        plot_qft(result, folder, stem="qft")
    m = result.analysis.metrics
    return path, (f"all specs met: {result.analysis.all_specs_met}; high-frequency gain {m.hf_gain_db:.1f} dB, "
                  f"crossover {m.crossover_rad_s:.3g} rad/s")


def _run_closed_loop(case: LoadedCase, folder: Path, attrs: dict, plot: bool):
    from hydrosize.artefacts import write_closed_loop
    from hydrosize.closedloop.run import run_closed_loop
    spec = _optimised_case(case.spec, folder)
    section = spec.closed_loop
    qft = folder / "qft.h5"
    # The pipeline's design only where the section names no controller of its own.
    use_qft = (spec.qft is not None and qft.is_file() and section.controller is None
               and section.qft_artefact is None)
    result = run_closed_loop(LoadedCase(spec, case.path), qft_path=qft if use_qft else None)
    path = write_closed_loop(folder / "closed_loop.h5", result, spec.to_yaml(), attrs)
    if plot:
        from hydrosize.plots import plot_closed_loop
        plot_closed_loop(result, path.with_suffix(".png"), title=f"{case.name}: closed loop")
    settled = sum(1 for row in result.table() if row["status"] == "ok" and row["settling_time_s"] == row["settling_time_s"])
    return path, f"{settled} of {len(result.runs)} runs settled"


def _run_identify(case: LoadedCase, folder: Path, attrs: dict, plot: bool):
    from hydrosize.artefacts import write_identification
    from hydrosize.identify.pipeline import identify
    spec = _optimised_case(case.spec, folder)
    result = identify(LoadedCase(spec, case.path))
    path = write_identification(folder / "identify.h5", result, spec.to_yaml(), attrs)
    if plot:
        from hydrosize.plots import plot_identification
        plot_identification(result, path.with_suffix(""))
    flagged = sum(1 for c in result.cases if c.flags)
    return path, f"{len(result.cases)} cases, {flagged} flagged"


RUNNERS = {"optimize": _run_optimize, "identify": _run_identify, "qft-design": _run_qft,
           "closed-loop": _run_closed_loop}
INPUTS = {"optimize": (), "identify": ("optimize",), "qft-design": ("identify",),
          "closed-loop": ("optimize", "qft-design")}


def run_pipeline(case: LoadedCase, stages=None, force: bool = False, report=None, plot: bool = False) -> PipelineResult:
    """Run the stages the case has sections for, skipping the up-to-date ones.

    Parameters
    ----------
    case : LoadedCase
        The case; artefacts go to its output folder (``runs/<case>/``).
    stages : sequence of str, optional
        Run only these (in pipeline order); default every stage whose section
        the spec has.
    force : bool
        Rerun even the up-to-date stages.
    report : callable, optional
        ``report(StageOutcome)`` as each stage finishes or is skipped.
    plot : bool
        Write each stage's figures beside its artefact (stages that run).

    Returns
    -------
    PipelineResult
    """
    spec = case.spec
    folder = case.output_dir()
    folder.mkdir(parents=True, exist_ok=True)
    present = {stage: getattr(spec, SECTION[stage]) is not None for stage in ORDER}
    chosen = [s for s in ORDER if (stages is None and present[s]) or (stages is not None and s in stages)]
    for stage in chosen:
        if not present[stage]:
            raise UserError(f"{case.path}: stage {stage} needs a {SECTION[stage]} section")
    result = PipelineResult(case.name)
    for stage in ORDER:
        if stage not in chosen:
            continue
        inputs = {}
        for upstream in INPUTS[stage]:
            path = folder / ARTEFACTS[upstream]
            if path.is_file():
                inputs[upstream] = file_sha256(path)
        sections_hash = sections_sha256(spec, STAGE_SECTIONS[stage])
        artefact = folder / ARTEFACTS[stage]
        if not force and recorded(artefact) == (sections_hash, inputs):
            outcome = StageOutcome(stage, "skipped", artefact, "up to date")
        else:
            path, detail = RUNNERS[stage](case, folder, stamp(sections_hash, inputs), plot)
            outcome = StageOutcome(stage, "ran", path, detail)
        result.outcomes.append(outcome)
        if report is not None:
            report(outcome)
    return result
