"""The whole chain on one case, rerun incrementally.

The stages of :data:`hydrosize.stages.PIPELINE` (``calibrate → optimize →
identify → qft-design → closed-loop``), every artefact in ``runs/<case>/``. A
stage takes the upstream stages it names (its ``inputs``) that the case has
sections for: in memory those that ran in the same run (what their artefacts
hold), as artefacts those that were up to date. The later stages run on the
calibrated and optimised circuit, the QFT design on the identified family, the closed loop
on the QFT design. Each stage's artefact records the SHA-256 of the spec
sections it reads and of its inputs' files (root attributes
``pipeline_sections_sha256`` and ``pipeline_inputs``). A stage whose
recorded hashes match is skipped, so a second run does nothing and editing
one section reruns only the stages that read it and the ones after them.

The pipeline trusts no file it did not check. It keeps the SHA-256 of every
artefact it writes in ``runs/<case>/pipeline_ledger.json``: an artefact
edited, truncated or corrupted since (or written by someone else) is not up
to date, and its stage reruns. A spec a stage hands on beside its artefact
(``optimised.yaml``, ``calibrated.yaml``) is checked against the hash its
artefact records; missing, edited or left from another run, it is rewritten
from the artefact (which holds that spec).
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from hydrosize import interrupts
from hydrosize.artefacts import atomic_path, file_sha256, handed_on_matches
from hydrosize.errors import UserError
from hydrosize.specs import CaseSpec, LoadedCase
from hydrosize.specs.params import PathError, value_at
from hydrosize.stages import PIPELINE, Stage

__all__ = ["FILE_KEYS", "LEDGER", "as_written", "chosen_stages", "enter_in_ledger", "ledger",
           "PipelineResult", "recorded", "referenced_files", "run_pipeline", "sections_sha256",
           "stage_inputs", "StageOutcome", "staleness", "stamp"]


def sections_sha256(spec: CaseSpec, sections) -> str:
    """SHA-256 of the named sections of the resolved spec.

    Parameters
    ----------
    spec : CaseSpec
        The resolved spec.
    sections : iterable of str
        Section names (an absent section hashes as null).
    """
    data = spec.model_dump(mode="json")
    chosen = {name: data.get(name) for name in sections}
    return hashlib.sha256(json.dumps(chosen, sort_keys=True).encode()).hexdigest()




def recorded(path):
    """The ``(sections_sha256, inputs)`` an artefact recorded, or None (no such
    file, not stamped, incomplete, or of an artefact schema this hydrosize does not read).

    Parameters
    ----------
    path : path-like
        A stage's artefact.
    """
    import h5py

    from hydrosize.artefacts import ARTEFACT_SCHEMA_VERSION
    path = Path(path)
    if not path.is_file():
        return None
    try:
        with h5py.File(path, "r") as f:
            if ("pipeline_sections_sha256" not in f.attrs or f.attrs.get("incomplete", False)
                    or f.attrs.get("schema_version") != ARTEFACT_SCHEMA_VERSION):
                return None
            return str(f.attrs["pipeline_sections_sha256"]), json.loads(str(f.attrs["pipeline_inputs"]))
    except OSError:
        return None


def stamp(sections_hash: str, inputs: dict) -> dict:
    """The root attributes that record the hashes a stage ran with.

    Parameters
    ----------
    sections_hash : str
        :func:`sections_sha256` of the sections the stage reads.
    inputs : dict of str -> str
        Each input's name -> the SHA-256 of its file.
    """
    return {"pipeline_sections_sha256": sections_hash, "pipeline_inputs": json.dumps(inputs, sort_keys=True)}


@dataclass
class StageOutcome:
    """One stage of a pipeline run: ``ran`` or ``skipped`` (up to date).

    Attributes
    ----------
    stage : str
        The stage's name.
    action : str
        ``ran`` or ``skipped``.
    artefact : Path
        Its artefact.
    detail : str
        Ran: its summary's headline and why it ran; skipped: "up to date" (and a handed-on
        spec rewritten, if one was).
    """

    stage: str
    action: str
    artefact: Path
    detail: str = ""


@dataclass
class PipelineResult:
    """What a pipeline run did, stage by stage, and what failed in part
    (a stage's ``failures()``, e.g. diverged closed-loop runs).

    Attributes
    ----------
    case : str
        The case's name.
    outcomes : list of StageOutcome
        One per stage, in chain order.
    failures : list of str
        ``"<stage>: <failure>"`` lines; any makes the command exit 1.
    """

    case: str
    outcomes: list = field(default_factory=list)
    failures: list = field(default_factory=list)

    @property
    def ran(self) -> list:
        """The stages that ran (not up to date)."""
        return [o.stage for o in self.outcomes if o.action == "ran"]


def chosen_stages(case: LoadedCase, stages=None) -> list:
    """The pipeline stages to run, in order: those named (each needs its
    section), or every stage whose section the spec has.

    Parameters
    ----------
    case : LoadedCase
        The case (its spec, and the folder its relative paths are taken from).
    stages : list of str, optional
        Stage names (``--stages``); None: every pipeline stage the spec has a section for.

    Raises
    ------
    UserError
        An unknown stage name, or a named stage without its section.
    """
    names = [s.name for s in PIPELINE]
    if stages is not None:
        unknown = [s for s in stages if s not in names]
        if unknown:
            raise UserError(f"--stages: unknown stage {unknown[0]!r}; stages: {', '.join(names)}")
    present = [s for s in PIPELINE if getattr(case.spec, s.section) is not None]
    if stages is None:
        return present
    for s in PIPELINE:
        if s.name in stages and s not in present:
            case.section(s.section, s.name, s.docs)
    return [s for s in PIPELINE if s.name in stages]


def _own_value(spec, stage: Stage, key: str):
    """The spec's value at ``key``: a field of ``stage``'s section, or a path from the root."""
    try:
        return value_at(spec, key if "." in key else f"{stage.section}.{key}")
    except PathError:
        return None


def stage_inputs(case: LoadedCase, stage: Stage, folder: Path) -> dict:
    """The upstream artefacts ``stage`` takes: of stages the spec has a section
    for, whose artefact is in ``folder`` (a leftover of an earlier spec is not used).

    Parameters
    ----------
    case : LoadedCase
        The case (its spec, and the folder its relative paths are taken from).
    stage : Stage
        The stage whose inputs are looked for.
    folder : Path
        The case's artefact folder (``runs/<case>/``).
    """
    from hydrosize.stages import BY_NAME

    inputs = {}
    for name in stage.inputs:
        upstream = BY_NAME[name]
        path = folder / upstream.artefact
        # The stage's own section may name its own instead (a closed loop's given controller); a key
        # "section.field" looks in another section (verify runs closed_loop's controller).
        own = any(_own_value(case.spec, stage, key) is not None for key in stage.own_inputs.get(name, ()))
        if getattr(case.spec, upstream.section) is not None and path.is_file() and not own:
            inputs[name] = path
    return inputs


# Spec keys that name a file a stage reads (relative to the spec's folder).
FILE_KEYS = ("path", "family_from", "qft_artefact")


def referenced_files(case: LoadedCase, sections) -> list:
    """The files the named sections point to (a CSV command, rig records, an
    identify.h5 or qft.h5 given by path), resolved against the spec's folder.

    Parameters
    ----------
    case : LoadedCase
        The case (its spec, and the folder its relative paths are taken from).
    sections : iterable of str
        The sections whose file fields are read (:data:`FILE_KEYS`).
    """
    found = []

    def walk(node):
        if isinstance(node, dict):
            for key, value in node.items():
                if key in FILE_KEYS and isinstance(value, str):
                    found.append(Path(value) if Path(value).is_absolute() else case.base_dir / value)
                else:
                    walk(value)
        elif isinstance(node, list):
            for item in node:
                walk(item)

    data = case.spec.model_dump(mode="json")
    for name in sections:
        walk(data.get(name))
    return found


# The pipeline's record of what it wrote: artefact file name -> SHA-256.
LEDGER = "pipeline_ledger.json"


def ledger(folder: Path) -> dict:
    """The artefacts the pipeline wrote in ``folder`` and their SHA-256 (empty if none or unreadable).

    Parameters
    ----------
    folder : Path
        The case's artefact folder (``runs/<case>/``).
    """
    try:
        data = json.loads((Path(folder) / LEDGER).read_text())
    except (OSError, ValueError):
        return {}
    entries = data.get("artefacts") if isinstance(data, dict) else None
    return dict(entries) if isinstance(entries, dict) else {}


def enter_in_ledger(folder: Path, artefact: Path):
    """Record ``artefact``'s SHA-256 in the folder's ledger (atomically).

    Parameters
    ----------
    folder : Path
        The case's artefact folder (``runs/<case>/``).
    artefact : Path
        The artefact just written.
    """
    entries = ledger(folder)
    entries[Path(artefact).name] = file_sha256(artefact)
    with atomic_path(Path(folder) / LEDGER) as tmp:
        tmp.write_text(json.dumps({"artefacts": entries}, indent=1, sort_keys=True) + "\n")


def as_written(folder: Path, artefact: Path) -> bool:
    """The artefact is the one the pipeline wrote (its ledger hash matches).

    Parameters
    ----------
    folder : Path
        The case's artefact folder (``runs/<case>/``).
    artefact : Path
    """
    artefact = Path(artefact)
    return artefact.is_file() and ledger(folder).get(artefact.name) == file_sha256(artefact)


def staleness(case: LoadedCase, stage: Stage, folder: Path):
    """``(up_to_date, sections_hash, input hashes)`` of one stage as the folder stands:
    the upstream artefacts it takes and every file its sections name are hashed,
    and the stage's own artefact must be the one the pipeline wrote.

    Parameters
    ----------
    case : LoadedCase
        The case (its spec, and the folder its relative paths are taken from).
    stage : Stage
    folder : Path
        The case's artefact folder (``runs/<case>/``).
    """
    inputs = {name: file_sha256(path) for name, path in stage_inputs(case, stage, folder).items()}
    reads = stage.reads_of(case.spec)
    inputs.update({str(path): file_sha256(path) for path in referenced_files(case, reads) if path.is_file()})
    sections_hash = sections_sha256(case.spec, reads)
    artefact = folder / stage.artefact
    up_to_date = recorded(artefact) == (sections_hash, inputs) and as_written(folder, artefact)
    return up_to_date, sections_hash, inputs


def _stale_detail(folder: Path, artefact: Path) -> str:
    if not artefact.is_file() or recorded(artefact) is None or as_written(folder, artefact):
        return ""
    if artefact.name not in ledger(folder):
        return f"{artefact.name} is not in the pipeline's ledger ({LEDGER}); rerun"
    return f"{artefact.name} changed since the pipeline wrote it; rerun"


def run_pipeline(case: LoadedCase, stages=None, force: bool = False, report=None, plot: bool = False,
                 stop_requested=None) -> PipelineResult:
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
    stop_requested : callable, optional
        ``stop_requested() -> bool``, asked after each stage: True stops the
        chain there (a Ctrl-C or SIGTERM that came while a stage that cannot
        stop softly was running), as an interrupt.

    Returns
    -------
    PipelineResult

    Raises
    ------
    KeyboardInterrupt
        A stage was interrupted; the stages that finished are kept, and an
        interrupted optimisation is saved as incomplete.
    """
    folder = case.output_dir()
    chosen = chosen_stages(case, stages)
    folder.mkdir(parents=True, exist_ok=True)
    result = PipelineResult(case.name)
    ran = {}   # stage name -> its result: a stage downstream takes it in memory, not read back from disk
    for stage in chosen:
        artefact = folder / stage.artefact
        up_to_date, sections_hash, input_hashes = staleness(case, stage, folder)
        if up_to_date and not force:
            detail = "up to date"
            if not handed_on_matches(artefact):
                written = stage.result_type().read(artefact).write_handed_on(artefact)
                detail += f"; {written.name} was missing, edited or from another run: rewritten from {artefact.name}"
            outcome = StageOutcome(stage.name, "skipped", artefact, detail)
        else:
            why = _stale_detail(folder, artefact)
            inputs = {name: ran.get(name, path) for name, path in stage_inputs(case, stage, folder).items()}
            stage_result = stage.run_function()(case, inputs=inputs)
            ran[stage.name] = stage_result
            with interrupts.held():  # the artefact and its ledger entry, whatever signal comes
                stage_result.write(artefact, stamp(sections_hash, input_hashes))
                if stage_result.incomplete:  # saved, never up to date; the chain stops here
                    raise KeyboardInterrupt
                enter_in_ledger(folder, artefact)
            if plot:
                stage_result.save_figures(artefact)
            outcome = StageOutcome(stage.name, "ran", artefact,
                                   stage_result.summary()[0] + (f" ({why})" if why else ""))
            result.failures += [f"{stage.name}: {line}" for line in stage_result.failures()]
        result.outcomes.append(outcome)
        if report is not None:
            report(outcome)
        if stop_requested is not None and stop_requested():
            raise KeyboardInterrupt
    return result
