"""The two design chains of issue 18, each ending on the ``verify`` grid.

- **Sequential** (the thesis): size the valves for open-loop RMS jerk, identify the
  family with the ``identify`` section's experiments on the sized circuit, design one
  QFT controller and prefilter on it.
- **Co-design**: from where the sequential chain ends, design a controller and
  prefilter per direction (on the model linearised in steady motion, or on the
  experiments, whichever scores better in that direction), size the valves for the
  scheduled closed loop on the ``verify`` grid with no run worse than the sequential
  chain's, and again (``codesign.rounds``); the last pair is designed on the final valves.

Both chains are scored run by run with the ``optimize`` section's closed-loop
weights (:func:`~hydrosize.codesign.problem.closed_loop_score`). They run in memory:
each identification goes to its QFT design, and each design to the closed loops
that judge it, as results (stage inputs take results as well as artefacts), so a
run writes nothing but the ``codesign.h5`` asked for.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from hydrosize.codesign.problem import ClosedLoopSizingProblem, closed_loop_score
from hydrosize.errors import UserError
from hydrosize.specs import LoadedCase

__all__ = ["DIRECTIONS", "CandidateRedesign", "ChainResult", "codesign_chain", "design", "design_on", "direction_score",
           "grid_scores", "linearised_identify", "Loop", "on_verify_grid", "sequential_chain", "Steps"]

DIRECTIONS = ("extension", "retraction")


@dataclass(eq=False)
class ChainResult:
    """One chain's design and its ``verify`` grid.

    Attributes
    ----------
    name : str
        ``sequential`` or ``co-design``.
    parameters : dict
        The sized valves: each free parameter's value.
    controllers : list of str
        The controller pairs the loop runs (one, or one per direction), each described.
    verification : VerificationResult
        The grid's runs.
    scores : ndarray
        Each grid point's closed-loop score, ``(directions, loads, speeds)``.
    evaluations : int
        Candidate circuits evaluated by the sizing.
    steps : Steps
        What ran, and the wall time of each timed step.
    wall_time_s : float
    final_spec : CaseSpec or None
        The sequential chain's last spec (its sized circuit, the loop section without a
        controller), for a co-design that starts from it; None otherwise. Not stored.
    design : tuple or None
        ``(QftResult, name)``: the sequential chain's design, for the same; not stored.
    """

    name: str
    parameters: dict
    controllers: list
    verification: object
    scores: np.ndarray
    evaluations: int
    steps: list = field(default_factory=lambda: Steps())
    wall_time_s: float = float("nan")
    # The sequential chain's last spec and design, for a co-design that starts from it (not stored).
    final_spec: object = field(default=None, repr=False)
    design: tuple = field(default=None, repr=False)

    def step_lines(self) -> list:
        """Each step, with its wall time where it was timed."""
        times = self.steps.wall_times_s() if isinstance(self.steps, Steps) else [float("nan")] * len(self.steps)
        return [text if not np.isfinite(t) else f"{text} ({t:.1f} s)" for text, t in zip(self.steps, times)]

    @property
    def mean_score(self) -> float:
        """The mean score over the grid (inf if a run diverged)."""
        return float(np.mean(self.scores))


def grid_scores(verification, weights, duration_s: float) -> np.ndarray:
    """Each grid point's closed-loop score, ``(directions, loads, speeds)``.

    Parameters
    ----------
    verification : VerificationResult
        The grid's runs.
    weights : ClosedLoopWeights
        Each metric's weight (``optimize.closed_loop_weights``).
    duration_s : float
        The runs' length, s: the settling time of a run that never settles.
    """
    scores = np.empty(verification.shape)
    for i, direction in enumerate(verification.directions):
        for j, load in enumerate(verification.loads_kg):
            for k, speed in enumerate(verification.speeds_m_s):
                scores[i, j, k] = closed_loop_score(verification.run_at(direction, load, speed), weights, duration_s)
    return scores


def _replaced(spec, **sections):
    """``spec`` with whole sections replaced by dicts (validated again)."""
    data = spec.model_dump(mode="json")
    data.update(sections)
    return type(spec).model_validate(data)


def _timed(steps, what, call):
    started = time.perf_counter()
    value = call()
    steps.append(what)
    steps.seconds[len(steps) - 1] = time.perf_counter() - started
    return value


class Steps(list):
    """What a chain did, in order (texts), and the wall time of the timed ones
    (``seconds``: index -> s; the machine's, so kept apart from the texts).

    Parameters
    ----------
    *args : iterable of str, optional
        At most one: the steps' texts so far (as :class:`list` takes it), none of them timed.
    """

    def __init__(self, *args):
        super().__init__(*args)
        self.seconds = {}

    def wall_times_s(self) -> list:
        """Each step's wall time, NaN for an untimed one."""
        return [self.seconds.get(i, float("nan")) for i in range(len(self))]


def linearised_identify(spec, direction: str) -> dict:
    """The ``identify`` section for one direction's linearised family (``codesign.mean_speed_m_s``).

    Parameters
    ----------
    spec : CaseSpec
        The case, with ``identify`` and ``codesign`` sections.
    direction : {"extension", "retraction"}
        The direction of the steady motion the model is linearised about.

    Returns
    -------
    dict
        The section as JSON-ready data.
    """
    section = spec.identify.model_dump(mode="json")
    section.update(linearised=True, direction=direction, asymmetric=None, measured=None,
                   mean_speed_m_s=spec.codesign.mean_speed_m_s, workers=spec.codesign.workers)
    return section


def design(case: LoadedCase, spec, label: str, direction=None):
    """Identify a family on ``spec``'s circuit and design a QFT controller and prefilter on it.

    ``direction`` None: the ``identify`` section's own experiments (the sequential chain's
    family); ``extension`` or ``retraction``: that direction's linearised family. Returns
    ``(QftResult, name)``, the name ``<label>_<direction or experiments>``.

    Parameters
    ----------
    case : LoadedCase
        The case (its file locates the spec's relative paths).
    spec : CaseSpec
        The spec in hand: its circuit, ``identify``, ``qft`` and ``codesign`` sections.
    label : str
        The chain and round the design is for (``sequential``, ``round1``, ``final``).
    direction : {None, "extension", "retraction"}, optional
        Which family, as above.
    """
    name = f"{label}_{direction or 'experiments'}"
    if direction is not None:
        section = linearised_identify(spec, direction)
    else:
        section = {**spec.identify.model_dump(mode="json"), "workers": spec.codesign.workers}
    return design_on(case, spec, section, name)


def design_on(case: LoadedCase, spec, identify_section: dict, name: str, warm_start=None):
    """Identify with ``identify_section`` on ``spec``'s circuit and design on that family, in
    memory (the identification is the design's input as a result). Returns ``(QftResult, name)``.

    Parameters
    ----------
    case : LoadedCase
        The case (its file locates the spec's relative paths).
    spec : CaseSpec
        The spec in hand: its circuit and ``qft`` section.
    identify_section : dict
        The ``identify`` section to identify with, replacing the spec's.
    name : str
        What the design is called; handed back beside it.
    warm_start : QftResult or (Zpk, Zpk), optional
        A design for nearby valves: the QFT searches start from it (``design_qft``).
    """
    from hydrosize.identify import identify_plants
    from hydrosize.qft import design_qft

    loaded = LoadedCase(_replaced(spec, identify=identify_section), case.path)
    return design_qft(loaded, inputs={"identify": identify_plants(loaded)}, warm_start=warm_start), name


class CandidateRedesign:
    """The controller pair(s) designed for a candidate circuit of the co-design's sizing
    (``codesign.redesign: candidate``): each direction's family of the round's kind (the
    circuit linearised in that direction, or the ``identify`` section's experiments) identified
    on the candidate, and its QFT design started from the round's design (``warm_start``).

    A picklable callable for :class:`~hydrosize.codesign.problem.ClosedLoopSizingProblem`'s
    ``redesign``: it holds the case's file, each direction's kind and the round's controllers
    and prefilters, not the designs.

    Parameters
    ----------
    case_path : path-like or None
        The case's file (its folder locates the spec's relative paths).
    kinds : dict
        ``direction -> "linearised" | "experiments" | None`` (None: no design, the direction
        is not run).
    warm : dict
        ``direction -> (controller, prefilter)`` (:class:`~hydrosize.lti.Zpk`): the round's pair.
    """

    def __init__(self, case_path, kinds: dict, warm: dict):
        self.case_path, self.kinds, self.warm = case_path, dict(kinds), dict(warm)

    def designs(self, spec) -> dict:
        """``direction -> QftResult`` (or None) for the candidate ``spec``: one design per family,
        shared by the directions of the experiments.

        Parameters
        ----------
        spec : CaseSpec
            The candidate: its circuit, ``identify``, ``qft``, ``codesign`` sections.

        Raises
        ------
        UserError
            A family that cannot be identified on this circuit, or a design that cannot be made.
        """
        case, made, out = LoadedCase(spec, self.case_path), {}, {}
        for direction in DIRECTIONS:
            kind = self.kinds.get(direction)
            if kind is None:
                out[direction] = None
                continue
            key = "experiments" if kind == "experiments" else direction
            if key not in made:
                section = (linearised_identify(spec, direction) if kind == "linearised"
                           else spec.identify.model_dump(mode="json"))
                section["workers"] = 1    # the candidates are the parallel work
                made[key] = design_on(case, spec, section, f"candidate_{key}", warm_start=self.warm[direction])[0]
            out[direction] = made[key]
        return out

    def __call__(self, spec):
        """``(sampled, retraction)`` pairs for the candidate ``spec`` as the round's loop runs them
        (retraction None where one design runs both ways); None where no design could be made.

        Parameters
        ----------
        spec : CaseSpec
            The candidate (its ``closed_loop`` section names no controller).
        """
        from hydrosize.closedloop.run import retraction_controller, sampled_controller

        try:
            designed = self.designs(spec)
        except UserError:
            return None
        ext, ret = designed["extension"], designed["retraction"]
        section = spec.closed_loop
        sampled = sampled_controller(section, None, ext if ext is not None else ret)
        retraction = retraction_controller(section, None, ret) if ext is not None and ret is not None else None
        return sampled, retraction


@dataclass(frozen=True)
class Loop:
    """The designs a chain's closed loop runs: ``(QftResult, name)`` for both directions, or
    for extension with ``retraction`` its own (a loop scheduled by direction).

    Attributes
    ----------
    design : tuple
        ``(QftResult, name)``: the design the loop runs (both directions, or extension).
    retraction : tuple or None
        ``(QftResult, name)`` of retraction's own design; None: ``design`` runs both ways.
    """

    design: tuple
    retraction: tuple = None

    def inputs(self) -> dict:
        """The closed loop's inputs: the designs as results (the section names no controller)."""
        from hydrosize.closedloop.run import RETRACTION_INPUT

        inputs = {"qft-design": self.design[0]}
        if self.retraction is not None:
            inputs[RETRACTION_INPUT] = self.retraction[0]
        return inputs

    def names(self) -> dict:
        """``{"sampled": name, "retraction": name or None}``: what each pair is called."""
        return {"sampled": self.design[1], "retraction": None if self.retraction is None else self.retraction[1]}


def _controller_line(which: str, designed) -> str:
    head = designed.summary()
    return f"{which}: " + " ".join(line.strip() for line in head[1:3])


def _loop_section(spec) -> dict:
    """The ``closed_loop`` section with no controller of its own: the chain's designs are its inputs."""
    section = spec.closed_loop.model_dump(mode="json")
    section.update(controller=None, prefilter=None, qft_artefact=None, retraction=None)
    return section


def on_verify_grid(spec) -> dict:
    """The ``closed_loop`` section with the ``verify`` grid's loads and steps: the co-design sizes
    on the grid it is judged on.

    Parameters
    ----------
    spec : CaseSpec
        The case, with ``closed_loop`` and ``verify`` sections.

    Returns
    -------
    dict
        The section as JSON-ready data.
    """
    section = spec.closed_loop.model_dump(mode="json")
    section.update(loads_kg=list(spec.verify.loads_kg), references_m_s=spec.verify.references_m_s())
    return section


def direction_score(case, spec, designed, direction: str, reference=None) -> float:
    """One design's (a QftResult's) closed-loop objective over the ``closed_loop`` runs of one
    direction (penalised where a run is worse than ``reference``, the runs' scores on the whole grid).

    Parameters
    ----------
    case : LoadedCase
        The case (its folder locates the spec's relative paths).
    spec : CaseSpec
        The spec in hand: its circuit, ``optimize`` weights and ``closed_loop`` runs.
    designed : QftResult
        The design whose controller and prefilter the loop runs.
    direction : {"extension", "retraction"}
        The runs kept: the positive reference steps for extension, the negative for retraction.
    reference : array_like, optional
        One score per ``closed_loop`` run of both directions (loads outer, steps inner): the
        scores no run of this direction may exceed without penalty; None: the plain mean.
    """
    loop = _loop_section(spec)
    sign = 1.0 if direction == "extension" else -1.0
    keep = [sign * r > 0 for r in loop["references_m_s"]]
    loop["references_m_s"] = [r for r, k in zip(loop["references_m_s"], keep) if k]
    if reference is not None:
        reference = np.asarray(reference).reshape(len(loop["loads_kg"]), len(keep))[:, keep].ravel()
    optimize = {**spec.optimize.model_dump(mode="json"), "objective": "closed_loop"}
    problem = ClosedLoopSizingProblem(_replaced(spec, closed_loop=loop, optimize=optimize), case.base_dir, reference,
                                      inputs={"qft-design": designed})
    return float(problem(problem.baseline()))


def _verify(case, spec, loop: Loop, steps, what):
    from hydrosize.verify import verify_design

    verification = _timed(steps, what, lambda: verify_design(LoadedCase(spec, case.path), workers=spec.codesign.workers,
                                                      inputs=loop.inputs()))
    # Each pair by the design it is (the chain's designs have no file).
    closed = verification.closed_loop
    for attribute, name in loop.names().items():
        sampled = getattr(closed, attribute)
        if sampled is not None:
            sampled.source = f"codesign's design {name}"
    return verification


def _sizing(case, spec, objective, steps, what, reference=None, loop=None, redesign=None):
    from functools import partial

    from hydrosize.optimize import size_valves

    budget = spec.codesign.max_evals or spec.optimize.max_evals
    optimize = spec.optimize.model_dump(mode="json")
    optimize.update(objective=objective, max_evals=budget, workers=spec.codesign.workers)
    if objective == "closed_loop":
        optimize["mnm"]["start"] = "baseline"   # a refinement of the valves in hand, not a search from the centre
        optimize["target_rms_jerk_m_s3"] = None  # a target in m/s^3 means nothing for this objective
        if spec.optimize.method != "mnm":
            steps.append(f"{what}: {spec.optimize.method} searches the whole box (only MNM starts from the valves "
                         f"in hand); the valves in hand stay unless it finds better")
    options = {}
    if objective == "closed_loop":
        options["problem_type"] = partial(ClosedLoopSizingProblem, reference_scores=reference, inputs=loop.inputs(),
                                          redesign=redesign)
    return _timed(steps, what, lambda: size_valves(LoadedCase(_replaced(spec, optimize=optimize), case.path),
                                                   **options))


def _with_circuit(spec, sized):
    return _replaced(spec, circuit=sized.optimised_spec.circuit.model_dump(mode="json"))


def sequential_chain(case: LoadedCase, progress=None) -> ChainResult:
    """RMS-jerk sizing, the ``identify`` section's family on the sized circuit, one QFT design.

    Parameters
    ----------
    case : LoadedCase
        The case, with ``codesign``, ``optimize``, ``identify``, ``qft``, ``closed_loop`` and
        ``verify`` sections.
    progress : callable, optional
        ``progress(0, None, detail)`` as each step starts.
    """
    started, steps, spec = time.perf_counter(), Steps(), case.spec
    _say(progress, "sequential: sizing the valves for open-loop RMS jerk")
    sized = _sizing(case, spec, "rms_jerk", steps, "sizing for RMS jerk")
    spec = _with_circuit(spec, sized)
    _say(progress, "sequential: identifying the family on the sized circuit and one QFT design")
    designed, name = _timed(steps, "identification and QFT design", lambda: design(case, spec, "sequential"))
    spec = _replaced(spec, closed_loop=_loop_section(spec))
    loop = Loop((designed, name))
    _say(progress, "sequential: the verify grid")
    verification = _verify(case, spec, loop, steps, "verify grid")
    chain = ChainResult("sequential", sized.best_parameters, [_controller_line("both directions", designed)],
                        verification, grid_scores(verification, spec.optimize.closed_loop_weights,
                                                  spec.closed_loop.duration_s),
                        int(sized.result.nfev), steps, time.perf_counter() - started)
    chain.final_spec, chain.design = spec, (designed, name)
    return chain


def codesign_chain(case: LoadedCase, progress=None, start=None) -> ChainResult:
    """Alternate designs per direction (valves fixed) and closed-loop sizing (pair fixed).

    The loop is sized and judged on the ``verify`` grid. In each round, every direction takes
    the better, by the closed-loop objective over that direction's runs, of the design on its
    linearised family and the design on the ``identify`` section's experiments; the valves are
    then sized for the scheduled loop (MNM starting from the valves in hand), with the pair
    redesigned for every candidate (:class:`CandidateRedesign`) under ``codesign.redesign:
    candidate``. The last designs are made on the final valves, and again each direction keeps
    the best of them, the sized candidate's own design and the pair the round began with.

    ``start``: the sequential chain's result. Its valves are where the sizing starts, its
    design is the first round's design on the experiments, and its scores are the reference
    no run may exceed (:func:`~hydrosize.codesign.problem.penalised_mean`): the co-design
    begins where the sequential chain ends and looks only for improvements on every point.

    Parameters
    ----------
    case : LoadedCase
        The case, with ``codesign``, ``optimize``, ``identify``, ``qft``, ``closed_loop`` and
        ``verify`` sections.
    progress : callable, optional
        ``progress(0, None, detail)`` as each step starts.
    start : ChainResult, optional
        The sequential chain's result, as above; None: the co-design starts from the case's
        own valves, with no reference.

    Raises
    ------
    UserError
        A direction on the verify grid for which no design could be made.
    """
    started, steps, spec = time.perf_counter(), Steps(), case.spec
    evaluations, parameters = 0, {}
    # A design depends only on the circuit (and the direction): one made on these valves before is reused.
    designs = {}

    def designed(label, tag, direction=None):
        key = (spec.circuit.model_dump_json(), direction)
        what = f"the {direction} design on the linearised circuit" if direction else "the design on the experiments"
        if key in designs:
            steps.append(f"{label}: {what}: the valves are unchanged, so it is the one made before")
            return designs[key]
        _say(progress, f"co-design {label}: {what}")
        try:
            designs[key] = _timed(steps, f"{label}: {what}", lambda: design(case, spec, tag, direction))
        except UserError as error:  # e.g. no steady operating point: no family, so no candidate
            steps.append(f"{label}: no {what[4:]}: {error}")
            designs[key] = None
        return designs[key]

    spec = _replaced(spec, closed_loop=on_verify_grid(spec))
    reference = None
    if start is not None:
        spec = _replaced(spec, circuit=start.final_spec.circuit.model_dump(mode="json"))
        parameters = dict(start.parameters)
        reference = np.array([closed_loop_score(run, spec.optimize.closed_loop_weights, spec.closed_loop.duration_s)
                              for run in start.verification.closed_loop.runs])
        designs[(spec.circuit.model_dump_json(), None)] = start.design
        steps.append("started from the sequential chain's valves and design")
    pair = {}

    def choose(label, candidates):
        for direction in DIRECTIONS:
            options = candidates[direction]
            if direction not in spec.verify.directions:  # no run to judge it by: the experiments' design
                pair[direction] = next((o for o in options if o[2] == "the experiments"), options[0])
                steps.append(f"{label}: {direction} is not on the verify grid; it takes the design on "
                             f"{pair[direction][2]}")
                continue
            scores = [direction_score(case, spec, designed_, direction, reference) for designed_, _, _ in options]
            best = int(np.argmin(scores))
            pair[direction] = options[best]
            steps.append(f"{label}: {direction} takes the design on {options[best][2]} (objective {scores[best]:.4g}; "
                         + ", ".join(f"{o[2]} {v:.4g}" for o, v in zip(options, scores)) + ")")

    redesign = None    # the last sizing's CandidateRedesign (codesign.redesign: candidate)
    for round_ in range(1, spec.codesign.rounds + 2):
        final = round_ == spec.codesign.rounds + 1
        label = "final" if final else f"round {round_}"
        tag = "final" if final else f"round{round_}"
        experiments = designed(label, tag)
        own = {}
        if final and redesign is not None:
            # The designs the sized candidate was scored with (the same families, started from the
            # same pair): the final choice holds them beside the cold designs.
            try:
                own = _timed(steps, f"{label}: the sized candidate's own designs", lambda: redesign.designs(spec))
            except UserError as error:
                steps.append(f"{label}: no design of the sized candidate's own: {error}")
        candidates = {}
        for direction in DIRECTIONS:
            on_grid = direction in spec.verify.directions
            # A direction with no run to judge it by takes the design on the experiments: no other is made.
            linearised = designed(label, tag, direction) if on_grid else None
            options = [(*linearised, f"the linearised {direction}")] if linearised is not None else []
            options += [(*experiments, "the experiments")] if experiments is not None else []
            if own.get(direction) is not None:
                options.append((own[direction], f"final_candidate_{direction}", "the sized candidate's own design"))
            if final and pair[direction][1] not in [o[1] for o in options]:
                options.append((*pair[direction][:2], "the last sizing's pair"))
            if not options and not on_grid:
                options = [(None, None, "no design")]
            if not options:
                raise UserError(f"codesign: no {direction} design could be made on the circuit in hand "
                                f"(see the steps: {'; '.join(steps[-2:])})")
            candidates[direction] = options
        choose(label, candidates)
        ext, ret = (pair[d][:2] if pair[d][0] is not None else None for d in DIRECTIONS)
        loop = Loop(ext or ret, ret if ext is not None else None)
        spec = _replaced(spec, closed_loop=_loop_section(spec))
        if final:
            break
        if spec.codesign.redesign == "candidate":
            kinds = {d: (None if pair[d][0] is None else
                         "experiments" if pair[d][2] == "the experiments" else "linearised") for d in DIRECTIONS}
            warm = {d: (pair[d][0].controller, pair[d][0].prefilter) for d in DIRECTIONS if pair[d][0] is not None}
            redesign = CandidateRedesign(case.path, kinds, warm)
        _say(progress, f"co-design {label}: sizing the valves for the scheduled closed loop"
                       + (", its controllers designed for every candidate" if redesign is not None else ""))
        sized = _sizing(case, spec, "closed_loop", steps, f"{label}: sizing for the closed loop"
                        + (" (a design per candidate)" if redesign is not None else ""), reference, loop, redesign)
        evaluations += int(sized.result.nfev)
        parameters = sized.best_parameters
        spec = _with_circuit(spec, sized)
    _say(progress, "co-design: the verify grid")
    verification = _verify(case, spec, loop, steps, "verify grid")
    return ChainResult("co-design", parameters,
                       [_controller_line(f"{d} (on {pair[d][2]})", pair[d][0]) if pair[d][0] is not None
                        else f"{d}: none (not on the verify grid, and no design could be made)" for d in DIRECTIONS],
                       verification, grid_scores(verification, spec.optimize.closed_loop_weights,
                                                 spec.closed_loop.duration_s),
                       evaluations, steps, time.perf_counter() - started)


def _say(progress, detail):
    if progress is not None:
        progress(0, None, detail)
