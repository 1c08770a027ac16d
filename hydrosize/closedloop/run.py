"""Run a case's ``closed_loop`` section: every reference step at every load,
in parallel, with step-response metrics.

The thesis's C2/F2 retracting at 245 kg (the shipped case runs 20 steps):

>>> from hydrosize import load_case, run_closed_loop
>>> case = load_case("configs/cbv_closed_loop.yaml")
>>> case.spec.closed_loop.loads_kg, case.spec.closed_loop.references_m_s = [245], [-0.03]
>>> result = run_closed_loop(case, workers=1)
>>> [(run.name, run.status) for run in result.runs]
[('245kg_-0.03m_s', 'ok')]
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from hydrosize.circuits import layout as L
from hydrosize.circuits.parameters import initial_state, parameter_vector, state_names
from hydrosize.closedloop.kernel import advance_loop, start_loop
from hydrosize.closedloop.metrics import step_metrics
from hydrosize.closedloop.result import ClosedLoopResult, ClosedLoopRun, SampledController
from hydrosize.errors import UserError
from hydrosize.lti import UNITY, discretise
from hydrosize.sim import metrics as sim_metrics
from hydrosize.sim.chunks import CHUNK_TARGET_S, chunk_ends
from hydrosize.sim.integrate import METHODS, STATUS_OK
from hydrosize.specs import as_loaded_case

__all__ = ["FIRST_CHUNK_SAMPLES", "RETRACTION_INPUT", "closed_loop_runs", "loop_settings",
           "retraction_controller", "run_closed_loop", "run_loop", "sampled_controller"]


def _envelope(system, t, step_time_s, size):
    after = t >= step_time_s
    values = np.zeros_like(t)
    if after.sum() > 1:
        values[after] = system.step(t[after] - t[after][0])
    return size * values


# The first chunk of a closed-loop run, samples (of steps_per_sample steps each).
FIRST_CHUNK_SAMPLES = 64


def run_loop(y0, params, reference, sos_c, sos_f, step_s, steps_per_sample, saturation_v, dead_band_v,
             anti_windup, method, rtol, sos_c_retraction=None, sos_f_retraction=None, scheduled=False, *,
             first_chunk_samples=FIRST_CHUNK_SAMPLES, chunk_target_s=CHUNK_TARGET_S):
    """:func:`hydrosize.closedloop.kernel.closed_loop`'s run and answer, bit for bit,
    in chunks of about ``chunk_target_s`` of wall time (``None``: every chunk
    ``first_chunk_samples``), a pending Ctrl-C or SIGTERM acted on between them.
    Without a retraction pair, the extension pair runs alone.

    Parameters
    ----------
    y0 : ndarray
        Initial circuit state.
    params : ndarray
        Circuit parameter vector (:func:`hydrosize.circuits.parameters.parameter_vector`).
    reference : ndarray
        Reference velocity at each controller sample, m/s.
    sos_c, sos_f : ndarray
        ``(n, 6)`` second-order sections of C(z) and F(z).
    step_s : float
        Integration step, s.
    steps_per_sample : int
        Integration steps per controller sample.
    saturation_v : float
        The pump command is clipped to ``±saturation_v``, V.
    dead_band_v : float
        Dead-band compensation, V, added as ``sign(u) * value`` to every
        non-zero controller output.
    anti_windup : bool
        Hanus's conditioning of a saturated controller
        (:func:`hydrosize.closedloop.kernel.controller_step`).
    method : int
        ``METHOD_RKC``, ``METHOD_TRBDF2`` or ``METHOD_RK4``
        (:data:`hydrosize.sim.integrate.METHODS`).
    rtol : float
        The substepping methods' tolerance (unused by RK4).
    sos_c_retraction, sos_f_retraction : ndarray, optional
        The retraction pair's sections; None (either): not scheduled.
    scheduled : bool
        Schedule the pairs by the reference's sign (retraction's on a
        negative reference).
    first_chunk_samples : int
        Samples of the first chunk.
    chunk_target_s : float or None
        Wall time each later chunk aims at, s; None keeps every chunk at
        ``first_chunk_samples``.
    """
    step_s, steps_per_sample, rtol = float(step_s), int(steps_per_sample), float(rtol)
    if sos_c_retraction is None or sos_f_retraction is None:
        sos_c_retraction, sos_f_retraction, scheduled = sos_c, sos_f, False
    y, zc, zf, work, states, aux, filtered, error, command, saturated, position, zc_r, zf_r, active = start_loop(
        y0, params, reference.shape[0], sos_c.shape[0], sos_f.shape[0], method, rtol, sos_c_retraction.shape[0],
        sos_f_retraction.shape[0])
    status, rows, bad = STATUS_OK, 0, -1
    for end in chunk_ends(lambda: position[0], reference.shape[0], first_chunk_samples, chunk_target_s):
        status, rows, bad = advance_loop(y, params, reference, sos_c, sos_f, step_s, steps_per_sample,
                                         float(saturation_v), float(dead_band_v), bool(anti_windup), method, zc,
                                         zf, work, states, aux, filtered, error, command, saturated, position, end,
                                         sos_c_retraction, sos_f_retraction, bool(scheduled), zc_r, zf_r, active)
        if status != STATUS_OK:
            break
    return status, rows, bad, states, aux, filtered, error, command, saturated, active


def _run_one(task):
    (spec, load_kg, reference_m_s, sos_c, sos_f, sos_retraction, settings) = task
    circuit = spec.circuit
    load = spec.load.model_copy(update={"attached_mass_kg": float(load_kg)})
    params = parameter_vector(circuit, load)
    y0 = initial_state(circuit, load, spec.initial)
    rate = settings["sample_rate_hz"]
    n = int(round(settings["duration_s"] * rate)) + 1
    t = np.arange(n) / rate
    reference = np.where(t >= settings["step_time_s"], reference_m_s, 0.0)
    status, rows, bad, states, aux, filtered, error, command, saturated, _ = run_loop(
        y0, params, reference, sos_c, sos_f, settings["step_s"], settings["steps_per_sample"],
        settings["saturation_v"], settings["dead_band_v"], settings["anti_windup"], METHODS[spec.method],
        spec.rtol or 0.0, *(sos_retraction or (None, None)), sos_retraction is not None)
    message = ""
    if status != STATUS_OK:
        message = (f"diverged at t = {rows / rate:.4g} s in state {state_names(params)[bad]} "
                   f"(status {status}); the loop is unstable or the step too large")
    t = t[:rows]
    m = spec.metrics
    jerk = sim_metrics.jerk(aux[:rows, L.ACCELERATION], rate, m.jerk_filter,
                            min(m.jerk_cutoff_hz, 0.4 * rate), m.jerk_filter_order)
    return ClosedLoopRun(
        load_kg=float(load_kg), reference_step_m_s=float(reference_m_s), t=t, reference=reference[:rows],
        filtered_reference=filtered[:rows], v=states[:rows, L.V], x=states[:rows, L.X], error=error[:rows],
        command=command[:rows], saturated=saturated[:rows], p_A=states[:rows, L.P_A], p_B=states[:rows, L.P_B],
        jerk=jerk, lower=None, upper=None, status="ok" if status == STATUS_OK else "diverged", message=message)


#: The input key of a retraction design given from outside the section (a chain's, in memory): the
#: loop is then scheduled by direction, ``inputs["qft-design"]`` its extension design.
RETRACTION_INPUT = "qft-design (retraction)"


def sampled_controller(section, base_dir=None, qft_path=None, source=None) -> SampledController:
    """C and F of a ``closed_loop`` section, continuous and sampled: given inline,
    from the section's ``qft_artefact``, or from ``qft_path`` (the qft-design
    input, an artefact or a result in memory) where the section names neither.

    A ``qft.h5`` that stores a sampled design (``qft.discretise``) gives that
    very C(z), F(z): the loop runs what ``qft-design`` analysed.

    Parameters
    ----------
    section : ClosedLoopSpec
    base_dir : path-like, optional
        Folder the section's ``qft_artefact`` is relative to.
    qft_path : path-like or QftResult, optional
        A ``qft.h5`` given from outside the section (``--qft``, the pipeline's), or the
        design in memory (a chain's).
    source : str, optional
        What the pair is called in messages and the artefact (default the file, or
        the design's case for a result in memory).

    Returns
    -------
    SampledController

    Raises
    ------
    UserError
        No controller anywhere, one both in the section and in ``qft_path``,
        an unreadable ``qft.h5``, or a stored sampled design at another rate
        than ``closed_loop.sample_rate_hz``.
    """
    from hydrosize.qft import QftResult

    sample_s = 1.0 / section.sample_rate_hz

    def sample(system):
        return discretise(system, sample_s, section.discretisation, section.prewarp_rad_s)

    if qft_path is None and section.qft_artefact is None:
        if section.controller is None:
            raise UserError("closed_loop: no controller; give closed_loop.controller or closed_loop.qft_artefact, "
                            "or pass --qft PATH (the pipeline passes its qft.h5)")
        controller = section.controller.to_zpk()
        prefilter = section.prefilter.to_zpk() if section.prefilter else UNITY
        return SampledController(controller, prefilter, sample(controller), sample(prefilter), "spec")
    if qft_path is not None:
        named = [key for key in ("controller", "prefilter", "qft_artefact") if getattr(section, key) is not None]
        if named:
            raise UserError(f"closed_loop.{named[0]} and the qft-design artefact {qft_path} (--qft, or the "
                            f"pipeline's qft.h5) both give the loop's C and F; give one or the other")
        path = qft_path if isinstance(qft_path, QftResult) else Path(qft_path)
    else:
        path = Path(section.qft_artefact)
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
    if isinstance(path, QftResult):
        design, path = path, source or f"the qft-design result of {path.spec.name or 'the case'}"
    else:
        design, path = QftResult.read(path), source or path
    stored_c = design.controller_discrete
    if stored_c is None:
        return SampledController(design.controller, design.prefilter, sample(design.controller),
                                 sample(design.prefilter), str(path))
    if abs(stored_c.sample_time_s - sample_s) > 1e-9 * sample_s:
        raise UserError(
            f"closed_loop.sample_rate_hz: {section.sample_rate_hz:g} Hz, but {path} holds a controller "
            f"designed and analysed at {1 / stored_c.sample_time_s:g} Hz (qft.discretise.sample_time_s); "
            f"make the two agree")
    return SampledController(design.controller, design.prefilter, stored_c, design.prefilter_discrete, str(path))


def retraction_controller(section, base_dir=None, design=None, source=None):
    """The sampled pair of ``section.retraction`` (:func:`sampled_controller` with the section's
    sampling), or of ``design`` (a ``qft.h5`` or a QftResult: a chain's retraction design in
    memory, where the section schedules none); None for a loop that is not scheduled by direction.

    Parameters
    ----------
    section : ClosedLoopSpec
        The ``closed_loop`` section (its sampling, and its ``retraction`` pair if any).
    base_dir : path-like, optional
        Folder a ``qft_artefact`` of the retraction pair is relative to.
    design : path-like or QftResult, optional
        A retraction design given from outside the section; refused when the
        section has a ``retraction`` of its own.
    source : str, optional
        What ``design`` is called in messages and the artefact (see :func:`sampled_controller`).

    Raises
    ------
    UserError
        Both ``design`` and ``section.retraction``, or as :func:`sampled_controller`.
    """
    if design is not None:
        if section.retraction is not None:
            raise UserError("closed_loop.retraction and a retraction design given from outside the section both "
                            "give the retraction's C and F; give one or the other")
        return sampled_controller(section.model_copy(update={"controller": None, "prefilter": None,
                                                              "qft_artefact": None}), base_dir, design, source)
    if section.retraction is None:
        return None
    pair = section.retraction
    return sampled_controller(section.model_copy(update={
        "controller": pair.controller, "prefilter": pair.prefilter, "qft_artefact": pair.qft_artefact}), base_dir)


def loop_settings(spec) -> dict:
    """What every run of a case's ``closed_loop`` section shares: sampling, steps per sample,
    saturation, the dead band compensated, anti-windup.

    Parameters
    ----------
    spec : CaseSpec
        A case with a ``closed_loop`` section; without a
        ``closed_loop.dead_band_compensation_v`` the pump's input dead band is compensated.
    """
    section = spec.closed_loop
    sample_s = 1.0 / section.sample_rate_hz
    dead_band = section.dead_band_compensation_v
    if dead_band is None:
        dead_band = spec.circuit.pump.input_dead_band_v
    return {"sample_rate_hz": section.sample_rate_hz, "duration_s": section.duration_s,
            "step_time_s": section.step_time_s, "step_s": spec.step_s,
            "steps_per_sample": int(round(sample_s / spec.step_s)), "saturation_v": section.saturation_v,
            "dead_band_v": float(dead_band), "anti_windup": section.anti_windup}


def closed_loop_runs(spec, sampled: SampledController, retraction, settings, executor=None, progress=None) -> list:
    """Every (load, reference step) run of ``spec.closed_loop`` with the sampled pair(s), their
    envelopes and metrics; serial without an ``executor``. ``progress(done, total, name)``
    after each batch of one run per worker.

    Parameters
    ----------
    spec : CaseSpec
        The case: its circuit, load, initial state, solver, metrics and
        ``closed_loop`` section (loads, reference steps, envelope, settling band).
    sampled : SampledController
        The C(z), F(z) pair the runs use (extension's when scheduled).
    retraction : SampledController or None
        The pair in force on negative references; None: not scheduled.
    settings : dict
        What every run shares, from :func:`loop_settings`.
    executor : executor, optional
        Runs the runs (``map`` and ``workers``); None: serial in this process.
    progress : callable, optional
        ``progress(done, total, name)``: runs done, runs in all, the last run's name.
    """
    section = spec.closed_loop
    sos_c, sos_f = sampled.controller_discrete.sos, sampled.prefilter_discrete.sos
    sos_retraction = None if retraction is None else (retraction.controller_discrete.sos,
                                                       retraction.prefilter_discrete.sos)
    tasks = [(spec, load, reference, sos_c, sos_f, sos_retraction, settings)
             for load in section.loads_kg for reference in section.references_m_s]
    runs = []
    if executor is None:
        runs = [_run_one(task) for task in tasks]
    else:
        # Batches of one run per worker let the progress display move; without one, one batch.
        batch = max(1, executor.workers) if progress is not None else len(tasks)
        for first in range(0, len(tasks), batch):
            runs += executor.map(_run_one, tasks[first:first + batch])
            if progress is not None:
                progress(len(runs), len(tasks), runs[-1].name)
    lower_tf = section.tracking_lower.to_zpk() if section.tracking_lower else None
    upper_tf = section.tracking_upper.to_zpk() if section.tracking_upper else None
    for run in runs:
        if lower_tf is not None and upper_tf is not None:
            run.lower = _envelope(lower_tf, run.t, section.step_time_s, run.reference_step_m_s)
            run.upper = _envelope(upper_tf, run.t, section.step_time_s, run.reference_step_m_s)
        envelope = (run.lower, run.upper) if run.lower is not None else None
        if run.status == "ok":
            run.metrics = step_metrics(run.t, run.reference, run.v, run.command, run.saturated, run.jerk,
                                       section.step_time_s, section.settling_band, envelope)
    return runs


def run_closed_loop(case, *, workers=None, progress=None, inputs=None, executor=None) -> ClosedLoopResult:
    """Run every (load, reference step) of a case's ``closed_loop`` section.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        A case with a ``closed_loop`` section (a :class:`LoadedCase` also
        gives the folder its ``qft_artefact`` is relative to).
    workers : int, optional
        Override the section's ``workers``.
    progress : callable, optional
        ``progress(done, total, detail)``: runs done, runs in all, the last
        run's name; called after each batch of one run per worker.
    inputs : dict of str to path-like or result, optional
        ``"calibrate"``, ``"optimize"``: a ``calibrate.h5``, an ``optimize.h5``
        whose circuit the runs use (the optimised one last); ``"qft-design"``: a ``qft.h5``
        (or a QftResult in memory) whose C and F they run, where the section names no
        controller of its own; :data:`RETRACTION_INPUT`: the retraction's design of a loop
        scheduled by direction, where the section schedules none.
    executor : executor, optional
        Use this executor (e.g. a Dask one) instead of local processes.

    Returns
    -------
    ClosedLoopResult
        A run that diverged has ``status="diverged"``, its message, and the
        samples up to the failure.

    Raises
    ------
    SpecError
        The case has no ``closed_loop`` section.
    UserError
        No controller, or two (see :func:`sampled_controller`); an unreadable input artefact.
    """
    from hydrosize.executors import make_executor

    case = as_loaded_case(case)
    inputs = inputs or {}
    case.section("closed_loop", "closed-loop", "docs/closed-loop.md")
    if inputs:
        from hydrosize.optimize import with_upstream_circuit
        case = with_upstream_circuit(case, inputs)
    spec = case.spec
    section = spec.closed_loop
    sampled = sampled_controller(section, case.base_dir, inputs.get("qft-design"))
    retraction = retraction_controller(section, case.base_dir, inputs.get(RETRACTION_INPUT))
    settings = loop_settings(spec)
    own = executor is None
    executor = executor or make_executor(section.workers if workers is None else workers)
    started = time.perf_counter()
    try:
        if progress is not None:
            scheduled = "" if retraction is None else f" (retraction: {retraction.source})"
            progress(0, len(section.loads_kg) * len(section.references_m_s),
                     f"closed loop of {case.name}: {len(section.loads_kg)} loads x "
                     f"{len(section.references_m_s)} reference steps on {executor.workers} "
                     f"worker(s), C and F from {sampled.source}{scheduled}")
        runs = closed_loop_runs(spec, sampled, retraction, settings, executor, progress)
    finally:
        if own:
            executor.close()
    return ClosedLoopResult(runs=runs, sampled=sampled, sample_rate_hz=section.sample_rate_hz,
                            wall_time_s=time.perf_counter() - started, spec=spec, retraction=retraction)
