"""Run a case's ``closed_loop`` section: every reference step at every load,
in parallel, with step-response metrics (layer 2).

>>> from hydrosize.specs import load_case
>>> from hydrosize.closedloop.run import run_closed_loop
>>> result = run_closed_loop(load_case("configs/cbv_closed_loop.yaml"))   # doctest: +SKIP
>>> result.table()[0]["settling_time_s"]                                  # doctest: +SKIP
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from hydrosize.circuits import layout as L
from hydrosize.circuits.parameters import STATE_NAMES, initial_state, parameter_vector
from hydrosize.errors import UserError
from hydrosize.lti import UNITY, DiscreteFilter, Zpk, discretise
from hydrosize.closedloop.kernel import closed_loop
from hydrosize.closedloop.metrics import step_metrics
from hydrosize.sim import metrics as sim_metrics
from hydrosize.sim.integrate import METHODS, STATUS_OK
from hydrosize.specs import CaseSpec, LoadedCase


@dataclass
class ClosedLoopRun:
    """One reference step at one load, sampled at the controller rate (SI units)."""

    load_kg: float
    reference_step_m_s: float
    t: np.ndarray
    reference: np.ndarray
    filtered_reference: np.ndarray
    v: np.ndarray
    x: np.ndarray
    error: np.ndarray
    command: np.ndarray
    saturated: np.ndarray
    p_A: np.ndarray
    p_B: np.ndarray
    jerk: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    metrics: dict = field(default_factory=dict)
    status: str = "ok"
    message: str = ""

    @property
    def name(self) -> str:
        """``<load>kg_<+/-reference>``, the run's group name in the artefact."""
        return f"{self.load_kg:g}kg_{self.reference_step_m_s:+g}m_s"

    @property
    def direction(self) -> str:
        """``extension`` or ``retraction``."""
        return "extension" if self.reference_step_m_s > 0 else "retraction"


@dataclass
class ClosedLoopResult:
    """Every run, the controller and prefilter (continuous and discrete)."""

    runs: list
    controller: Zpk
    prefilter: Zpk
    sos_controller: np.ndarray
    sos_prefilter: np.ndarray
    sample_rate_hz: float
    wall_time_s: float

    def table(self) -> list:
        """One row per run: load, reference, direction, status and every metric."""
        return [{"load_kg": r.load_kg, "reference_m_s": r.reference_step_m_s, "direction": r.direction,
                 "status": r.status, **r.metrics} for r in self.runs]


def _envelope(system, t, step_time_s, size):
    if system is None:
        return None
    after = t >= step_time_s
    values = np.zeros_like(t)
    if after.sum() > 1:
        values[after] = system.step(t[after] - t[after][0])
    return size * values


def _run_one(task):
    (spec, load_kg, reference_m_s, sos_c, sos_f, settings) = task
    circuit = spec.circuit
    load = spec.load.model_copy(update={"attached_mass_kg": float(load_kg)})
    params = parameter_vector(circuit, load)
    y0 = initial_state(circuit, load, spec.initial)
    rate = settings["sample_rate_hz"]
    n = int(round(settings["duration_s"] * rate)) + 1
    t = np.arange(n) / rate
    reference = np.where(t >= settings["step_time_s"], reference_m_s, 0.0)
    status, rows, bad, states, aux, filtered, error, command, saturated = closed_loop(
        y0, params, reference, sos_c, sos_f, settings["step_s"], settings["steps_per_sample"],
        settings["saturation_v"], settings["dead_zone_v"], settings["anti_windup"], METHODS[spec.method], spec.rtol or 0.0)
    message = ""
    if status != STATUS_OK:
        message = (f"diverged at t = {rows / rate:.4g} s in state {STATE_NAMES[bad]} "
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


@dataclass
class SampledController:
    """What the sampled loop runs: C and F, continuous and sampled, and where they came from.

    Attributes
    ----------
    controller, prefilter : Zpk
    controller_discrete, prefilter_discrete : DiscreteFilter
    source : str
        ``spec`` (the section's own C and F, sampled with its settings), or the
        ``qft.h5`` path (its stored sampled pair, or its continuous pair
        sampled with the section's settings where it stores none).
    """

    controller: Zpk
    prefilter: Zpk
    controller_discrete: DiscreteFilter
    prefilter_discrete: DiscreteFilter
    source: str


def sampled_controller(section, base_dir=None, qft_path=None) -> SampledController:
    """C and F of a ``closed_loop`` section, continuous and sampled: given inline,
    or from a ``qft.h5`` (``qft_path`` overrides the section's ``qft_artefact``).

    A ``qft.h5`` that stores a sampled design (``qft.discretise``) gives that
    very C(z), F(z): the loop runs what ``qft-design`` analysed.

    Returns
    -------
    SampledController

    Raises
    ------
    UserError
        No controller anywhere, or a stored sampled design at another rate
        than ``closed_loop.sample_rate_hz``.
    """
    from pathlib import Path

    sample_s = 1.0 / section.sample_rate_hz
    path = qft_path or section.qft_artefact
    if path is not None:
        from hydrosize.qft.artefact import read_qft
        path = Path(path)
        if not path.is_absolute() and base_dir is not None and qft_path is None:
            path = Path(base_dir) / path
        design = read_qft(path)
        stored_c, stored_f = design.controller_discrete, design.prefilter_discrete
        if stored_c is not None:
            if abs(stored_c.sample_time_s - sample_s) > 1e-9 * sample_s:
                raise UserError(
                    f"closed_loop.sample_rate_hz: {section.sample_rate_hz:g} Hz, but {path} holds a controller "
                    f"designed and analysed at {1 / stored_c.sample_time_s:g} Hz (qft.discretise.sample_time_s); "
                    f"make the two agree")
            return SampledController(design.controller, design.prefilter, stored_c, stored_f, str(path))
        controller, prefilter, source = design.controller, design.prefilter, str(path)
    elif section.controller is None:
        raise UserError("closed_loop: no controller; give closed_loop.controller or closed_loop.qft_artefact, "
                        "or pass --qft PATH (the pipeline passes its qft.h5)")
    else:
        controller = section.controller.to_zpk()
        prefilter = section.prefilter.to_zpk() if section.prefilter else UNITY
        source = "spec"
    return SampledController(
        controller, prefilter,
        discretise(controller, sample_s, section.discretisation, section.prewarp_rad_s),
        discretise(prefilter, sample_s, section.discretisation, section.prewarp_rad_s), source)


def run_closed_loop(case, workers=None, executor=None, qft_path=None) -> ClosedLoopResult:
    """Run every (load, reference step) of a case's ``closed_loop`` section.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        A case with a ``closed_loop`` section.
    workers : int, optional
        Override the section's ``workers``.
    executor : executor, optional
        Use this executor (e.g. a Dask one) instead of local processes.
    qft_path : path-like, optional
        Take C(s), F(s) from this ``qft.h5`` (overrides the section).

    Returns
    -------
    ClosedLoopResult
        A run that diverged has ``status="diverged"``, its message, and the
        samples up to the failure.
    """
    from hydrosize.executors import make_executor

    spec = case.spec if isinstance(case, LoadedCase) else case
    base_dir = case.base_dir if isinstance(case, LoadedCase) else None
    assert isinstance(spec, CaseSpec) and spec.closed_loop is not None
    section = spec.closed_loop
    sample_s = 1.0 / section.sample_rate_hz
    sampled = sampled_controller(section, base_dir, qft_path)
    sos_c, sos_f = sampled.controller_discrete.sos, sampled.prefilter_discrete.sos
    dead_zone = section.dead_zone_compensation_v
    if dead_zone is None:
        dead_zone = spec.circuit.pump.input_dead_band_v
    settings = {"sample_rate_hz": section.sample_rate_hz, "duration_s": section.duration_s,
                "step_time_s": section.step_time_s, "step_s": spec.step_s,
                "steps_per_sample": int(round(sample_s / spec.step_s)), "saturation_v": section.saturation_v,
                "dead_zone_v": float(dead_zone), "anti_windup": section.anti_windup}
    tasks = [(spec, load, reference, sos_c, sos_f, settings)
             for load in section.loads_kg for reference in section.references_m_s]
    own = executor is None
    executor = executor or make_executor(section.workers if workers is None else workers)
    started = time.perf_counter()
    try:
        runs = executor.map(_run_one, tasks)
    finally:
        if own:
            executor.close()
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
    return ClosedLoopResult(runs, sampled.controller, sampled.prefilter, sos_c, sos_f, section.sample_rate_hz,
                            time.perf_counter() - started)
