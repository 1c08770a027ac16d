"""Jitted fixed-step integration of the circuit right-hand side.

Three methods behind one entry point, :func:`integrate`, chosen by the spec's
``solver.method`` (defaults per configuration in ``hydrosize.specs``):

- ``rkc`` (:mod:`hydrosize.sim.rkc`): the explicit second-order
  Runge-Kutta-Chebyshev method, with as many stages as a bound on the
  stiffness asks (its stability interval grows with the square of the
  stage count) and the same local halving on its embedded error estimate.
  The default for configuration 1, whose stiffness (a chamber relaxing
  through an open POCV, ~1.5e4 1/s) lies on the negative real axis: 1 ms
  steps of about 6 stages, a quarter of RK4's right-hand-side evaluations
  and 3.7-5.1 times faster than RK4 at RK4's accuracy (docs/benchmarks.md).
- ``trbdf2`` (:mod:`hydrosize.sim.implicit`): L-stable implicit TR-BDF2 with
  Newton iterations that re-evaluate the right-hand side every iteration,
  so a valve opening inside a step is seen, and local halving of the step
  where Newton fails or the embedded error estimate exceeds ``rtol``. The
  stiff line nodes of configuration 2 (eigenvalues ~1e5 1/s behind an open
  CBV) then no longer set the step: 1 ms there, 13-20 times faster than
  RK4 at equal accuracy (docs/benchmarks.md).
  The default for configuration 2, where the CBVs' chatter defeats RKC's
  long steps.
- ``rk4``: the classical fourth-order Runge-Kutta method, whose step is
  set by the stiffest open valve: the reference the others are checked
  against.

A linearly implicit alternative (the Rosenbrock-W method ROS2) was tried
first and dropped: its Jacobian, taken before a valve opens, makes it
explicit on the mode the opening creates, and it diverged on the shipped
cases.

The command ``u`` is sampled on the step grid and interpolated linearly
inside a step. No step crosses a point of the grid, so a run cut at any of
them (a co-simulation's communication points, :mod:`hydrosize.fmu`) is the
same run. The integrator records the state, the command and the
auxiliary outputs every ``record_every`` steps (the auxiliary outputs are
computed only there), and stops at the first step whose state is not
finite or whose pressures leave the physical limits, or where TR-BDF2's
Newton does not converge even at the smallest substep, returning where and
why.
"""
import math

import numpy as np
from numba import njit

from hydrosize.circuits import layout as L
from hydrosize.circuits.rhs import circuit_rhs
from hydrosize.sim import implicit, rkc

__all__ = ["METHOD_RK4", "METHOD_RKC", "METHOD_TRBDF2", "METHODS", "POS_ROW", "POS_STEP",
           "POS_UNTIL_RECORD", "STATUS_NO_CONVERGENCE", "STATUS_NOT_FINITE", "STATUS_OK",
           "STATUS_PRESSURE_HIGH", "STATUS_PRESSURE_LOW", "TYPICAL_STATE", "advance_run", "command_at",
           "integrate", "newton_culprit", "rhs_at", "start_run", "step_once", "typical_state",
           "workspace"]

STATUS_OK = 0
STATUS_NOT_FINITE = 1
STATUS_PRESSURE_HIGH = 2
STATUS_PRESSURE_LOW = 3
STATUS_NO_CONVERGENCE = 4

METHOD_RK4 = 0
METHOD_TRBDF2 = 1
METHOD_RKC = 2
METHODS = {"rk4": METHOD_RK4, "trbdf2": METHOD_TRBDF2, "rkc": METHOD_RKC}
# A typical magnitude of each state: the floor of the error scale of the
# substepping methods, and the size of TR-BDF2's finite-difference probes.
# The line nodes of configuration 2 get 10 MPa, not the chambers' 1 MPa:
# they are small, their pressure jumps by MPa within a millisecond when a
# CBV or POCV switches, and it reaches the motion only through the valves
# it pilots. A 1 MPa floor there spent 14 % more work on configuration 2
# while the errors in RMS velocity and RMS jerk against a fine RK4 run moved
# by at most 3e-5 at 0-368 kg (docs/benchmarks.md).
TYPICAL_STATE = np.array([0.01, 0.01, 1e6, 1e6, 1e-5, 1e7, 1e7])


@njit(cache=True)
def command_at(u_grid, step_s, t_s):
    """Linear interpolation of the command sampled every ``step_s`` at time ``t_s``.

    Parameters
    ----------
    u_grid : ndarray
        Command in volts at ``k * step_s``, ``k = 0, 1, ...``.
    step_s : float
        Spacing of ``u_grid``, s.
    t_s : float
        Time, s; before 0 and past the grid's end the end values hold.
    """
    position = t_s / step_s
    k = int(position)
    if k >= u_grid.shape[0] - 1:
        return u_grid[u_grid.shape[0] - 1]
    if k < 0:
        return u_grid[0]
    w = position - k
    return (1.0 - w) * u_grid[k] + w * u_grid[k + 1]


@njit(cache=True)
def _rk4_step(y, u0, u_half, u1, h, p, k1, k2, k3, k4, tmp, aux):
    n = y.shape[0]
    circuit_rhs(y, u0, p, k1, aux, False)
    for i in range(n):
        tmp[i] = y[i] + 0.5 * h * k1[i]
    circuit_rhs(tmp, u_half, p, k2, aux, False)
    for i in range(n):
        tmp[i] = y[i] + 0.5 * h * k2[i]
    circuit_rhs(tmp, u_half, p, k3, aux, False)
    for i in range(n):
        tmp[i] = y[i] + h * k3[i]
    circuit_rhs(tmp, u1, p, k4, aux, False)
    for i in range(n):
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def _pressure_status(y, p, i):
    if y[i] > p[L.PRESSURE_LIMIT_HIGH]:
        return STATUS_PRESSURE_HIGH
    if y[i] < p[L.PRESSURE_LIMIT_LOW]:
        return STATUS_PRESSURE_LOW
    return STATUS_OK


@njit(cache=True)
def _check_state(y, p):
    """(status, index of the offending state) of a state after a step: every
    state finite, every pressure (the chambers, the line nodes, the lagged
    pilots of dynamic valves) within the divergence guard."""
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return STATUS_NOT_FINITE, i
    own = L.N_STATES_CONFIG2 if p[L.CONFIGURATION] == 2.0 else L.N_STATES_CONFIG1
    for i in range(L.P_A, own):
        if i == L.Q_PUMP:
            continue
        status = _pressure_status(y, p, i)
        if status != STATUS_OK:
            return status, i
    if p[L.VALVE_DYNAMICS] != 0.0:
        for block in L.DYN_BLOCKS:
            i = int(p[block + L.DYN_PILOT_STATE])
            if i >= 0:
                status = _pressure_status(y, p, i)
                if status != STATUS_OK:
                    return status, i
    return STATUS_OK, -1


@njit(cache=True)
def typical_state(p, n):
    """A typical magnitude of each of the ``n`` states of ``p``'s circuit:
    ``TYPICAL_STATE`` for the circuit's own, and for a dynamic valve's a full
    stroke (lift, and the held opening of a hysteretic one), the poppet's
    natural frequency (lift rate) and 1 MPa (its lagged pilot, as the chambers).

    Parameters
    ----------
    p : ndarray
        Parameter vector.
    n : int
        The state's length.
    """
    own = L.N_STATES_CONFIG2 if p[L.CONFIGURATION] == 2.0 else L.N_STATES_CONFIG1
    typical = np.ones(n)
    for i in range(min(own, n)):
        typical[i] = TYPICAL_STATE[i]
    for block in L.DYN_BLOCKS:
        lift = int(p[block + L.DYN_LIFT_STATE])
        if lift >= 0:
            typical[lift] = 1.0
            typical[lift + 1] = p[block + L.DYN_OMEGA]
        pilot = int(p[block + L.DYN_PILOT_STATE])
        if pilot >= 0:
            typical[pilot] = 1e6
    return typical


@njit(cache=True)
def workspace(y, u_v, p, method, rtol):
    """Scratch arrays of both methods for the state ``y``, the implicit
    method's started at ``y`` and the command ``u_v``: a tuple to pass to
    :func:`step_once`.

    The tuple is ``(k1, k2, k3, k4, tmp, aux, vec, mats, ctl)``: five vectors of
    the state's length (RK4's stages and scratch), the auxiliary outputs
    (length ``layout.N_AUX``), and the substepping methods' rows, matrices and
    scalars (:mod:`hydrosize.sim.implicit`'s ``vec``, ``mats``, ``ctl`` layout).

    Parameters
    ----------
    y : ndarray
        The state the run starts from; its length sets the arrays' size.
    u_v : float
        The command at the start, V.
    p : ndarray
        Parameter vector.
    method : int
        ``METHOD_RK4``, ``METHOD_TRBDF2`` or ``METHOD_RKC``; TR-BDF2 and RKC
        start their part of the workspace at ``y``.
    rtol : float
        TR-BDF2's and RKC's relative tolerance (unused by RK4).
    """
    n = y.shape[0]
    aux = np.empty(L.N_AUX)
    vec = np.zeros((implicit.N_ROWS, n))
    vec[implicit.TYPICAL] = typical_state(p, n)
    mats = np.zeros((implicit.N_MATS, n, n))
    ctl = np.zeros(implicit.N_CTL)
    if method == METHOD_TRBDF2:
        implicit.start(y, u_v, p, rtol, vec, mats, aux, ctl)
    elif method == METHOD_RKC:
        rkc.start(y, u_v, p, rtol, vec, aux, ctl)
    return (np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n), aux, vec, mats, ctl)


@njit(cache=True)
def step_once(y, h, u0, u_half, u1, p, method, work):
    """Advance ``y`` in place by one step ``h`` of ``method``, the command
    going from ``u0`` through ``u_half`` to ``u1``; False when TR-BDF2's
    Newton failed even at the smallest substep (``y`` is then the state
    after the last substep that succeeded).

    Parameters
    ----------
    y : ndarray
        The state, advanced in place.
    h : float
        The step, s.
    u0, u_half, u1 : float
        The command at the step's start, midpoint and end, V (``u_half`` is
        RK4's; TR-BDF2 and RKC interpolate linearly from ``u0`` to ``u1``).
    p : ndarray
        Parameter vector.
    method : int
        ``METHOD_RK4``, ``METHOD_TRBDF2`` or ``METHOD_RKC``.
    work : tuple
        The workspace of :func:`workspace`, made for the same ``method``.
    """
    k1, k2, k3, k4, tmp, aux, vec, mats, ctl = work
    if method == METHOD_TRBDF2:
        return implicit.advance(y, h, u0, u1, p, vec, mats, aux, ctl)
    if method == METHOD_RKC:
        return rkc.advance(y, h, u0, u1, p, vec, aux, ctl)
    _rk4_step(y, u0, u_half, u1, h, p, k1, k2, k3, k4, tmp, aux)
    return True


@njit(cache=True)
def newton_culprit(work):
    """After a failed TR-BDF2 step: the state Newton moved most (scaled).

    Parameters
    ----------
    work : tuple
        The workspace of :func:`workspace` the failed step ran in (its
        ``vec`` holds Newton's last update and the error weights).
    """
    vec = work[6]
    return np.argmax(np.abs(vec[implicit.DELTA]) * vec[implicit.WEIGHT])


# ``position``, the counters a run carries from one chunk to the next (besides
# the state and the workspace): the next row to record, the steps left until
# that record, and the steps taken.
POS_ROW = 0
POS_UNTIL_RECORD = 1
POS_STEP = 2


@njit(cache=True)
def start_run(y0, p, u_grid, n_steps, record_every, method, rtol):
    """Everything a run carries between chunks, its first sample recorded.

    Returns ``(y, last_good, work, states, aux_out, u_out, position)``, the
    arguments :func:`advance_run` carries on from: the state, the state
    before the last step, the workspace of :func:`workspace` (whose ``ctl``
    holds the methods' adaptive state: substep level, Newton's rate, the last
    error estimate, the command the carried derivative was taken at), the
    recorded arrays and the counters indexed by ``POS_*``.

    Parameters
    ----------
    y0 : ndarray
        Initial state (5 or 7 by configuration, then the dynamic valves'); copied.
    p : ndarray
        Parameter vector.
    u_grid : ndarray
        Command in volts at ``k * step_s``, ``k = 0 .. n_steps``.
    n_steps : int
        Number of steps of the whole run.
    record_every : int
        Record every this many steps; the recorded arrays get
        ``n_steps // record_every + 1`` rows.
    method : int
        ``METHOD_RK4``, ``METHOD_TRBDF2`` or ``METHOD_RKC``.
    rtol : float
        TR-BDF2's and RKC's relative tolerance (unused by RK4).
    """
    n = y0.shape[0]
    n_out = n_steps // record_every + 1
    states = np.empty((n_out, n))
    aux_out = np.empty((n_out, L.N_AUX))
    u_out = np.empty(n_out)
    y = y0.copy()
    last_good = y0.copy()
    work = workspace(y, u_grid[0], p, method, rtol)
    k1 = work[0]
    aux = work[5]
    circuit_rhs(y, u_grid[0], p, k1, aux)
    states[0, :] = y
    aux_out[0, :] = aux
    u_out[0] = u_grid[0]
    position = np.zeros(3, dtype=np.int64)
    position[POS_ROW] = 1
    position[POS_UNTIL_RECORD] = record_every
    return y, last_good, work, states, aux_out, u_out, position


@njit(cache=True)
def advance_run(y, last_good, p, u_grid, step_s, n_steps, record_every, method, work, states, aux_out, u_out,
                position, step_stop):
    """Carry a run of :func:`start_run` on from step ``position[POS_STEP]``
    until ``step_stop`` or the step that fails, updating every argument after
    ``method`` in place.

    A step reads the command at its two ends only, so a run in chunks is the
    same, bit for bit, as one call to ``n_steps``, whatever the chunks.

    Parameters
    ----------
    y : ndarray
        The state, advanced in place.
    last_good : ndarray
        The state before the last step, updated in place.
    p : ndarray
        Parameter vector.
    u_grid : ndarray
        Command in volts at ``k * step_s``, ``k = 0 .. n_steps``.
    step_s : float
        Fixed step, s.
    n_steps : int
        Number of steps of the whole run.
    record_every : int
        Record every this many steps.
    method : int
        ``METHOD_RK4``, ``METHOD_TRBDF2`` or ``METHOD_RKC``.
    work : tuple
        The workspace :func:`start_run` returned.
    states, aux_out, u_out : ndarray
        The recorded states, auxiliary outputs and commands, filled in place.
    position : ndarray of int64
        The counters indexed by ``POS_ROW``, ``POS_UNTIL_RECORD`` and
        ``POS_STEP``, updated in place.
    step_stop : int
        The step to stop at (this chunk's end).

    Returns
    -------
    status : int
        ``STATUS_OK`` or the reason the run stopped.
    failed_state : int
        Index of the state that failed (``-1`` if none).
    failed_time_s : float
        Time at the end of the failed step (``nan`` if none).

    On failure ``last_good`` is the state before the failed step and ``y``
    the state after it (see :func:`integrate`).
    """
    n = y.shape[0]
    k1, k2, k3, k4, tmp, aux, vec, mats, ctl = work
    rk4 = method == METHOD_RK4
    rkc_method = method == METHOD_RKC
    row = position[POS_ROW]
    until_record = position[POS_UNTIL_RECORD]
    step = position[POS_STEP]
    while step < step_stop:
        u0 = u_grid[step]
        u_end = u_grid[step + 1]
        for i in range(n):
            last_good[i] = y[i]
        converged = True
        if rk4:
            # Each method directly rather than through step_once: passing the
            # work tuple costs reference counting of its nine arrays every
            # step, ~15 % of an RK4 step.
            _rk4_step(y, u0, 0.5 * (u0 + u_end), u_end, step_s, p, k1, k2, k3, k4, tmp, aux)
        elif rkc_method:
            rkc.advance(y, step_s, u0, u_end, p, vec, aux, ctl)
        else:
            converged = implicit.advance(y, step_s, u0, u_end, p, vec, mats, aux, ctl)
        status, bad = _check_state(y, p) if converged else (STATUS_NO_CONVERGENCE, -1)
        if status != STATUS_OK:
            if status == STATUS_NO_CONVERGENCE:
                bad = newton_culprit(work)
                for i in range(n):
                    last_good[i] = y[i]
                    y[i] += vec[implicit.DELTA, i]
            position[POS_ROW] = row
            position[POS_UNTIL_RECORD] = until_record
            position[POS_STEP] = step
            return status, bad, (step + 1) * step_s
        step += 1
        until_record -= 1
        if until_record == 0:
            until_record = record_every
            circuit_rhs(y, u_end, p, k1, aux)
            # Element by element: a slice assignment costs numba a view and a
            # broadcast check each, more than the right-hand side.
            for i in range(n):
                states[row, i] = y[i]
            for i in range(L.N_AUX):
                aux_out[row, i] = aux[i]
            u_out[row] = u_end
            row += 1
    position[POS_ROW] = row
    position[POS_UNTIL_RECORD] = until_record
    position[POS_STEP] = step
    return STATUS_OK, -1, math.nan


@njit(cache=True)
def integrate(y0, p, u_grid, step_s, n_steps, record_every, method=METHOD_RK4, rtol=1e-4):
    """Integrate the circuit from ``y0`` for ``n_steps`` steps of ``step_s``, in one call.

    The same run as :func:`start_run` and :func:`advance_run` in chunks (which
    :func:`hydrosize.simulation.run_kernel` uses, so an interrupt is acted on
    between chunks), bit for bit.

    Parameters
    ----------
    y0 : ndarray
        Initial state (5 or 7 by configuration, then the dynamic valves').
    p : ndarray
        Parameter vector.
    u_grid : ndarray
        Command in volts at ``k * step_s``, ``k = 0 .. n_steps``.
    step_s : float
        Fixed step, s.
    n_steps : int
        Number of steps.
    record_every : int
        Record every this many steps (the output period over the step).
    method : int
        ``METHOD_RK4``, ``METHOD_TRBDF2`` or ``METHOD_RKC``.
    rtol : float
        TR-BDF2's and RKC's relative tolerance on their local error estimates
        (each state's scale is its magnitude plus ``TYPICAL_STATE``); unused by RK4.

    Returns
    -------
    status : int
        ``STATUS_OK`` or the reason the run stopped.
    n_recorded : int
        Rows of ``states``, ``aux`` and ``u_out`` filled.
    failed_state : int
        Index of the state that failed (``-1`` if none).
    failed_time_s : float
        Time at the end of the failed step (``nan`` if none).
    last_good : ndarray
        The state before the failed step (the final state if none failed).
    failed : ndarray
        The state after the failed step (the final state if none failed).
    states, aux_out, u_out : ndarray
        Recorded states, auxiliary outputs and commands.
    counts : ndarray
        Work done: right-hand-side evaluations, Jacobians, inversions of
        Newton's matrix and rejected substeps (TR-BDF2; RKC counts right-hand sides and
        rejections; zeros for RK4).
    """
    y, last_good, work, states, aux_out, u_out, position = start_run(y0, p, u_grid, n_steps, record_every,
                                                                     method, rtol)
    status, bad, failed_time_s = advance_run(y, last_good, p, u_grid, step_s, n_steps, record_every, method, work,
                                             states, aux_out, u_out, position, n_steps)
    counts = work[8][implicit.C_N_RHS:implicit.C_N_REJECTED + 1]
    if status == STATUS_OK:
        return STATUS_OK, position[POS_ROW], -1, math.nan, y, y, states, aux_out, u_out, counts
    return status, position[POS_ROW], bad, failed_time_s, last_good, y, states, aux_out, u_out, counts


@njit(cache=True)
def rhs_at(t_s, y, p, u_grid, step_s):
    """The circuit derivative at time ``t_s`` with the interpolated command,
    for reference solvers such as ``scipy.integrate.solve_ivp``.

    Parameters
    ----------
    t_s : float
        Time, s.
    y : ndarray
        The state.
    p : ndarray
        Parameter vector.
    u_grid : ndarray
        Command in volts at ``k * step_s`` (:func:`command_at`).
    step_s : float
        Spacing of ``u_grid``, s.
    """
    dydt = np.empty(y.shape[0])
    aux = np.empty(L.N_AUX)
    circuit_rhs(y, command_at(u_grid, step_s, t_s), p, dydt, aux)
    return dydt
