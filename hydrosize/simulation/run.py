"""Compose circuit, load, signal and solver into a simulation.

>>> from hydrosize import load_case, simulate
>>> result = simulate(load_case("configs/cbv_high_load.yaml"))
>>> bool(result.rms_jerk > 0)
True
"""
from __future__ import annotations

import functools
import time

import numpy as np

from hydrosize.circuits import layout as L
from hydrosize.circuits.parameters import initial_state, parameter_vector, state_names
from hydrosize.errors import SimulationDiverged
from hydrosize.sim import metrics, signals
from hydrosize.sim.chunks import CHUNK_TARGET_S, FIRST_CHUNK, chunk_ends
from hydrosize.sim.integrate import (METHODS, POS_ROW, POS_STEP, STATUS_NO_CONVERGENCE, STATUS_NOT_FINITE,
                                     STATUS_OK, STATUS_PRESSURE_HIGH, advance_run, start_run)
from hydrosize.simulation.result import VALVE_NAMES, SimulationResult
from hydrosize.specs import LoadedCase, as_loaded_case

__all__ = ["VALVES", "command_grid", "divergence", "run_kernel", "simulate"]

# Valve opening areas saved per configuration: name -> aux index.
_AREA_OUTPUT = {"pocv_a": L.AREA_POCV_A, "pocv_b": L.AREA_POCV_B, "cbv_a_pilot": L.AREA_CBV_A_PILOT,
                "cbv_a_check": L.AREA_CBV_A_CHECK, "cbv_b_pilot": L.AREA_CBV_B_PILOT,
                "cbv_b_check": L.AREA_CBV_B_CHECK, "relief_a": L.AREA_RELIEF_A, "relief_b": L.AREA_RELIEF_B}
VALVES = {configuration: {name: _AREA_OUTPUT[name] for name in names} for configuration, names in VALVE_NAMES.items()}

def command_grid(signal_spec, step_s, base_dir=None):
    """The command sampled on the step grid, and the number of steps.

    Except for a CSV command (whose file may change), the grid is computed
    once per signal and step and copied out: an optimiser simulates the same
    command thousands of times (a copy costs 1/50 of sampling it again, and a
    read-only array would make numba compile the kernels a second time).

    Parameters
    ----------
    signal_spec : SignalSpec
        The command.
    step_s : float
        The integration step, s.
    base_dir : path-like, optional
        Folder a CSV command's path is relative to.
    """
    if signal_spec.kind == "csv":
        return _sampled_grid(signal_spec, step_s, base_dir)
    u_grid, n_steps = _cached_grid(type(signal_spec), signal_spec.model_dump_json(), float(step_s))
    return u_grid.copy(), n_steps


def _sampled_grid(signal_spec, step_s, base_dir=None):
    duration = signals.duration_s(signal_spec, base_dir)
    n_steps = max(1, int(round(duration / step_s)))
    t = np.arange(n_steps + 1) * step_s
    return signals.sample(signal_spec, t, base_dir), n_steps


@functools.lru_cache(maxsize=32)
def _cached_grid(signal_type, signal_json, step_s):
    return _sampled_grid(signal_type.model_validate_json(signal_json), step_s)


def run_kernel(params, y0, u_grid, step_s, n_steps, record_every, method="trbdf2", rtol=1e-4, *,
               first_chunk_steps=FIRST_CHUNK, chunk_target_s=CHUNK_TARGET_S):
    """Integrate and raise :class:`SimulationDiverged` if the run left the physical domain
    (or, with TR-BDF2, Newton did not converge even at the smallest substep).

    The kernel runs in chunks of about ``chunk_target_s`` of wall time (the first
    ``first_chunk_steps`` steps; ``chunk_target_s=None`` keeps every chunk at that),
    and a pending Ctrl-C or SIGTERM is acted on between them
    (:class:`hydrosize.interrupts.Interrupted`). The answer is that of one call of
    :func:`hydrosize.sim.integrate.integrate`, bit for bit, whatever the chunks.

    Parameters
    ----------
    params : ndarray
        The parameter vector (:func:`hydrosize.circuits.parameters.parameter_vector`).
    y0 : ndarray
        The initial state.
    u_grid : ndarray
        The command on the step grid, V (:func:`command_grid`).
    step_s : float
        The integration step, s.
    n_steps : int
        Steps to take.
    record_every : int
        Steps per recorded sample.
    method : {'trbdf2', 'rkc', 'rk4'}
        The integrator.
    rtol : float
        The substepping methods' tolerance.
    first_chunk_steps : int
        Steps of the first chunk (the rest are sized by its wall time).
    chunk_target_s : float or None
        Wall time per chunk, s; None keeps every chunk at ``first_chunk_steps``.

    Returns
    -------
    tuple of ndarray
        The recorded ``(states, aux, u)``.
    """
    step_s, n_steps, record_every = float(step_s), int(n_steps), int(record_every)
    code = METHODS[method]
    u_grid = np.ascontiguousarray(u_grid, dtype=float)
    y, last, work, states, aux, u, position = start_run(
        np.ascontiguousarray(y0, dtype=float), params, u_grid, n_steps, record_every, code, float(rtol))
    status, bad, t_fail = STATUS_OK, -1, float("nan")
    for end in chunk_ends(lambda: position[POS_STEP], n_steps, first_chunk_steps, chunk_target_s):
        status, bad, t_fail = advance_run(y, last, params, u_grid, step_s, n_steps, record_every, code, work,
                                          states, aux, u, position, end)
        if status != STATUS_OK:
            break
    if status != STATUS_OK:
        raise divergence(params, status, bad, t_fail, y, last)
    rows = position[POS_ROW]
    return states[:rows], aux[:rows], u[:rows]


def divergence(params, status, bad, time_s, y, last) -> SimulationDiverged:
    """The error a run that stopped says: when, in which state, why, and the last good state.

    Parameters
    ----------
    params : ndarray
        The run's parameter vector.
    status : int
        The kernel's ``STATUS_*`` (not ``STATUS_OK``).
    bad : int
        Index of the state that failed.
    time_s : float
        Time at the end of the failed step, s.
    y, last : ndarray
        The state after the failed step, and before it.
    """
    reason = {STATUS_NOT_FINITE: "is not finite",
              STATUS_PRESSURE_HIGH: f"exceeds {params[L.PRESSURE_LIMIT_HIGH]:.3g} Pa",
              STATUS_NO_CONVERGENCE: "stopped Newton's iterations converging"}.get(
        status, f"is below {params[L.PRESSURE_LIMIT_LOW]:.3g} Pa")
    names = state_names(params)
    return SimulationDiverged(time_s, names[bad], y[bad], reason, dict(zip(names, last)))


def simulate(case, *, workers=None, progress=None, inputs=None, base_dir=None) -> SimulationResult:
    """Simulate a case.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        The validated spec (a :class:`LoadedCase` also gives the folder that
        relative paths in the spec are taken from).
    workers, progress, inputs
        Accepted for the shape every stage shares: one run uses one process,
        reports nothing and takes no upstream artefact.
    base_dir : path-like, optional
        Folder for relative paths when ``case`` is a bare :class:`CaseSpec`.

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationDiverged
        The state became non-finite or a pressure left the physical limits;
        the message names the time and the state.
    """
    if isinstance(case, LoadedCase):
        base_dir = case.base_dir
    loaded = as_loaded_case(case)
    loaded.section("circuit", "simulate", "docs/simulate.md")
    spec = loaded.spec
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    u_grid, n_steps = command_grid(spec.signal, spec.step_s, base_dir)
    started = time.perf_counter()
    step_s = spec.step_s
    states, aux, u = run_kernel(params, y0, u_grid, step_s, n_steps, spec.record_every,
                                spec.method, spec.rtol or 0.0)
    wall = time.perf_counter() - started
    return _result(spec, states, aux, u, wall)


def _result(spec, states, aux, u, wall_time_s) -> SimulationResult:
    m = spec.metrics
    rate = spec.solver.output_rate_hz
    t = np.arange(states.shape[0]) / rate
    a = aux[:, L.ACCELERATION]
    j = metrics.jerk(a, rate, m.jerk_filter, m.jerk_cutoff_hz, m.jerk_filter_order)
    configuration = spec.circuit.configuration
    return SimulationResult(
        t=t, u=u, x=states[:, L.X], v=states[:, L.V], a=a, jerk=j,
        p_A=states[:, L.P_A], p_B=states[:, L.P_B],
        p_a=aux[:, L.P_PORT_A], p_b=aux[:, L.P_PORT_B],
        Q_pump=aux[:, L.Q_PORT_A], Q_charge=aux[:, L.Q_CHARGE], F_load=aux[:, L.LOAD],
        quadrant=metrics.quadrants(states[:, L.V], aux[:, L.LOAD], aux[:, L.HYDRAULIC_FORCE],
                                   m.rest_velocity_m_s),
        valves={name: aux[:, index].copy() for name, index in VALVES[configuration].items()},
        configuration=configuration, rms_jerk=metrics.rms(j), wall_time_s=wall_time_s, spec=spec,
    )
