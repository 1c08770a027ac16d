"""The jitted closed loop: a sampled controller and prefilter (second-order
sections) driving the circuit, integrated between samples with the
command held (zero-order hold).

Scheduled by direction (issue 18), it carries two pairs: one for extension
(a positive reference), one for retraction (negative); a zero reference keeps
the pair in force. Both prefilters filter the reference throughout. The
controller not in force is conditioned on the applied command every sample
(Hanus's conditioning, as for anti-windup): its state is updated with the
error that would have made it output that command. When it takes over, the
rest of the mismatch (its proportional part acts on the actual error) is
put into the state of its last section, so its first output is the one the
outgoing controller would have given (bumpless transfer: the switch adds no
step of its own); an integrator keeps that offset, other sections let it
decay with their own dynamics. A strictly proper controller
cannot be conditioned; it runs on the error until it takes over."""
import math

import numpy as np
from numba import njit

from hydrosize.circuits import layout as L
from hydrosize.circuits.rhs import circuit_rhs
from hydrosize.sim import implicit, rkc
from hydrosize.sim.integrate import (METHOD_RK4, METHOD_RKC, STATUS_NO_CONVERGENCE, STATUS_OK, _check_state,
                                     _rk4_step, newton_culprit, workspace)

__all__ = ["advance_loop", "closed_loop", "controller_step", "sos_step", "start_loop", "take_over",
           "track_command"]


@njit(cache=True)
def sos_step(sos, state, x):
    """One sample through second-order sections (direct form II transposed).

    Parameters
    ----------
    sos : ndarray, shape (n, 6)
        Normalised sections (``b0 b1 b2 1 a1 a2`` rows).
    state : ndarray, shape (n, 2)
        The sections' states, updated in place.
    x : float
        The input sample.
    """
    for i in range(sos.shape[0]):
        y = sos[i, 0] * x + state[i, 0]
        state[i, 0] = sos[i, 1] * x - sos[i, 4] * y + state[i, 1]
        state[i, 1] = sos[i, 2] * x - sos[i, 5] * y
        x = y
    return x


@njit(cache=True)
def controller_step(sos, state, scratch, error, feedthrough, saturation_v, dead_band_compensation_v,
                    anti_windup):
    """One controller sample: the pump command and whether it saturated.

    The output gets the dead-zone compensation ``sign(u) * value`` and is
    clipped to ``±saturation_v``. With ``anti_windup`` and a saturated
    command, Hanus's conditioning (Hanus, Kinnaert & Henrotte 1987) updates
    ``state`` with the error that would have produced the applied command,
    so the state never winds up; a strictly proper controller
    (``feedthrough == 0``) holds its state instead.

    Parameters
    ----------
    sos : ndarray, shape (n, 6)
        Second-order sections of C(z).
    state : ndarray, shape (n, 2)
        The controller's state, updated in place.
    scratch : ndarray, shape (n, 2)
        Scratch of the state's shape (the trial sample).
    error : float
        The loop error this sample, m/s.
    feedthrough : float
        C(z)'s direct feedthrough, V per m/s: the product of the sections'
        ``b0`` (0 for a strictly proper controller).
    saturation_v : float
        The command is clipped to ``±saturation_v``, V.
    dead_band_compensation_v : float
        Added as ``sign(u) * value`` to a non-zero controller output, V.
    anti_windup : bool
        Condition the state on a saturated command (Hanus); without it the
        state moves on the unclipped output.
    """
    scratch[:, :] = state
    u_c = sos_step(sos, scratch, error)
    u = u_c
    if u_c > 0.0:
        u += dead_band_compensation_v
    elif u_c < 0.0:
        u -= dead_band_compensation_v
    clipped = min(max(u, -saturation_v), saturation_v)
    is_saturated = clipped != u
    if anti_windup and is_saturated:
        if feedthrough != 0.0:
            realisable = error + (clipped - (u - u_c) - u_c) / feedthrough
            sos_step(sos, state, realisable)
    else:
        state[:, :] = scratch
    return clipped, is_saturated


@njit(cache=True)
def track_command(sos, state, scratch, error, feedthrough, command, dead_band_compensation_v):
    """Condition a controller that is not in force on the applied ``command``: its state
    moves as if its error had been the one that makes it output ``command`` (its output
    before the dead-band compensation being ``command - sign(command) * compensation``).
    A strictly proper controller (``feedthrough == 0``) runs on ``error``.

    Parameters
    ----------
    sos : ndarray, shape (n, 6)
        Second-order sections of the controller not in force.
    state : ndarray, shape (n, 2)
        Its state, updated in place.
    scratch : ndarray, shape (n, 2)
        Scratch of the state's shape.
    error : float
        The loop error this sample, m/s.
    feedthrough : float
        Its direct feedthrough (the product of the sections' ``b0``), V per m/s.
    command : float
        The command applied this sample (the controller in force's, clipped), V.
    dead_band_compensation_v : float
        The dead-band compensation the command includes, V.
    """
    if feedthrough == 0.0:
        sos_step(sos, state, error)
        return
    scratch[:, :] = state
    u_c = sos_step(sos, scratch, error)
    wanted = command
    if command > 0.0:
        wanted -= dead_band_compensation_v
    elif command < 0.0:
        wanted += dead_band_compensation_v
    sos_step(sos, state, error + (wanted - u_c) / feedthrough)


@njit(cache=True)
def take_over(sos_in, state_in, scratch_in, sos_out, state_out, scratch_out, error):
    """Shift the state of the incoming controller's last section so that its output now,
    for ``error``, is the one the outgoing controller would give (the switch without a jump).

    Parameters
    ----------
    sos_in : ndarray, shape (n_in, 6)
        Second-order sections of the incoming controller.
    state_in : ndarray, shape (n_in, 2)
        Its state; the first state of its last section is shifted in place.
    scratch_in : ndarray, shape (n_in, 2)
        Scratch of ``state_in``'s shape.
    sos_out : ndarray, shape (n_out, 6)
        Second-order sections of the outgoing controller.
    state_out : ndarray, shape (n_out, 2)
        Its state (left as it is).
    scratch_out : ndarray, shape (n_out, 2)
        Scratch of ``state_out``'s shape.
    error : float
        The loop error this sample, m/s.
    """
    scratch_out[:, :] = state_out
    wanted = sos_step(sos_out, scratch_out, error)
    scratch_in[:, :] = state_in
    state_in[state_in.shape[0] - 1, 0] += wanted - sos_step(sos_in, scratch_in, error)


@njit(cache=True)
def start_loop(y0, p, n_samples, n_controller_sections, n_prefilter_sections, method, rtol,
               n_retraction_controller_sections=1, n_retraction_prefilter_sections=1):
    """Everything a closed-loop run carries between chunks: ``(y, zc, zf, work,
    states, aux_out, filtered, error, command, saturated, position, zc_r, zf_r,
    active)``, with ``position[0]`` the next sample and ``active[0]`` the pair in
    force (0 extension, 1 retraction; see :func:`advance_loop`).

    Parameters
    ----------
    y0 : ndarray
        Initial circuit state; copied.
    p : ndarray
        Circuit parameter vector.
    n_samples : int
        Controller samples of the run: the rows of the recorded arrays.
    n_controller_sections, n_prefilter_sections : int
        Sections of C(z) and F(z) (the rows of ``zc`` and ``zf``).
    method : int
        ``METHOD_RKC``, ``METHOD_TRBDF2`` or ``METHOD_RK4``.
    rtol : float
        The substepping methods' tolerance (unused by RK4).
    n_retraction_controller_sections, n_retraction_prefilter_sections : int
        Sections of the retraction pair (the rows of ``zc_r`` and ``zf_r``).
    """
    n = y0.shape[0]
    states = np.empty((n_samples, n))
    aux_out = np.empty((n_samples, L.N_AUX))
    filtered = np.empty(n_samples)
    error = np.empty(n_samples)
    command = np.empty(n_samples)
    saturated = np.zeros(n_samples, dtype=np.bool_)
    zc = np.zeros((n_controller_sections, 2))
    zf = np.zeros((n_prefilter_sections, 2))
    y = y0.copy()
    work = workspace(y, 0.0, p, method, rtol)
    position = np.zeros(1, dtype=np.int64)
    zc_r = np.zeros((n_retraction_controller_sections, 2))
    zf_r = np.zeros((n_retraction_prefilter_sections, 2))
    active = np.zeros(n_samples, dtype=np.int8)
    return y, zc, zf, work, states, aux_out, filtered, error, command, saturated, position, zc_r, zf_r, active


@njit(cache=True)
def _feedthrough(sos):
    value = 1.0
    for i in range(sos.shape[0]):
        value *= sos[i, 0]
    return value


@njit(cache=True)
def advance_loop(y, p, reference, sos_controller, sos_prefilter, step_s, steps_per_sample, saturation_v,
                 dead_band_compensation_v, anti_windup, method, zc, zf, work, states, aux_out, filtered, error,
                 command, saturated, position, sample_stop, sos_controller_r, sos_prefilter_r, scheduled, zc_r, zf_r,
                 active):
    """Carry a run of :func:`start_loop` on from sample ``position[0]`` to
    ``sample_stop`` (or the sample that fails), in place; ``(status, rows,
    failed_state)`` as :func:`closed_loop` returns them. Every state the loop
    carries is in the arguments, so a run in chunks is one run, bit for bit.
    With ``scheduled``, ``sos_controller_r``/``sos_prefilter_r`` run where the
    reference is negative (module docstring); ``active[k]`` records the pair.

    Parameters
    ----------
    y : ndarray
        Circuit state, advanced in place.
    p : ndarray
        Circuit parameter vector.
    reference : ndarray
        Reference velocity at each sample, m/s.
    sos_controller, sos_prefilter : ndarray
        ``(n, 6)`` second-order sections of C(z) and F(z) (extension's when scheduled).
    step_s : float
        Integration step, s.
    steps_per_sample : int
        Steps per controller sample.
    saturation_v : float
        The pump command is clipped to ``±saturation_v``, V.
    dead_band_compensation_v : float
        Added as ``sign(u) * value`` to every non-zero controller output, V.
    anti_windup : bool
        Hanus's conditioning (see :func:`controller_step`).
    method : int
        ``METHOD_RKC``, ``METHOD_TRBDF2`` or ``METHOD_RK4``.
    zc, zf : ndarray
        States of C(z) and F(z), updated in place.
    work : tuple
        The integrators' workspace (:func:`hydrosize.sim.integrate.workspace`).
    states, aux_out : ndarray
        Circuit state and auxiliary outputs at each sample, filled in place.
    filtered, error, command, saturated : ndarray
        Prefiltered reference (m/s), error (m/s), pump command (V) and whether
        it saturated at each sample, filled in place.
    position : ndarray of int64, shape (1,)
        The next sample, updated in place.
    sample_stop : int
        The sample to stop at (this chunk's end).
    sos_controller_r, sos_prefilter_r : ndarray
        The retraction pair (used only with ``scheduled``).
    scheduled : bool
        Schedule the pairs by the reference's sign (module docstring).
    zc_r, zf_r : ndarray
        States of the retraction pair, updated in place.
    active : ndarray of int8
        The pair in force at each sample (0 extension, 1 retraction), filled in place.
    """
    n = y.shape[0]
    zc_trial = np.zeros_like(zc)   # scratch of one sample
    zc_trial_r = np.zeros_like(zc_r)
    feedthrough = _feedthrough(sos_controller)
    feedthrough_r = _feedthrough(sos_controller_r)
    in_force = active[position[0] - 1] if position[0] > 0 else 0
    dydt, k2, k3, k4, tmp, aux, vec, mats, ctl = work
    rk4 = method == METHOD_RK4
    rkc_method = method == METHOD_RKC
    for k in range(position[0], sample_stop):
        position[0] = k + 1
        r = sos_step(sos_prefilter, zf, reference[k])
        switched = False
        if scheduled:
            r_retract = sos_step(sos_prefilter_r, zf_r, reference[k])
            before = in_force
            if reference[k] > 0.0:
                in_force = 0
            elif reference[k] < 0.0:
                in_force = 1
            switched = k > 0 and in_force != before
            if in_force == 1:
                r = r_retract
        active[k] = in_force
        e = r - y[L.V]
        if switched:
            if in_force == 0:
                take_over(sos_controller, zc, zc_trial, sos_controller_r, zc_r, zc_trial_r, e)
            else:
                take_over(sos_controller_r, zc_r, zc_trial_r, sos_controller, zc, zc_trial, e)
        if in_force == 0:
            clipped, is_saturated = controller_step(sos_controller, zc, zc_trial, e, feedthrough,
                                                    saturation_v, dead_band_compensation_v, anti_windup)
            if scheduled:
                track_command(sos_controller_r, zc_r, zc_trial_r, e, feedthrough_r, clipped,
                              dead_band_compensation_v)
        else:
            clipped, is_saturated = controller_step(sos_controller_r, zc_r, zc_trial_r, e, feedthrough_r,
                                                    saturation_v, dead_band_compensation_v, anti_windup)
            track_command(sos_controller, zc, zc_trial, e, feedthrough, clipped, dead_band_compensation_v)
        circuit_rhs(y, clipped, p, dydt, aux)
        for i in range(n):
            states[k, i] = y[i]
        for i in range(L.N_AUX):
            aux_out[k, i] = aux[i]
        filtered[k] = r
        error[k] = e
        command[k] = clipped
        saturated[k] = is_saturated
        for _ in range(steps_per_sample):
            # Each method directly: through step_once the work tuple's arrays
            # are reference-counted every step (see integrate.integrate).
            if rk4:
                _rk4_step(y, clipped, clipped, clipped, step_s, p, dydt, k2, k3, k4, tmp, aux)
            elif rkc_method:
                rkc.advance(y, step_s, clipped, clipped, p, vec, aux, ctl)
            elif not implicit.advance(y, step_s, clipped, clipped, p, vec, mats, aux, ctl):
                return STATUS_NO_CONVERGENCE, k + 1, newton_culprit(work)
        status, bad = _check_state(y, p)
        if status != STATUS_OK:
            return status, k + 1, bad
    return STATUS_OK, position[0], -1


@njit(cache=True)
def closed_loop(y0, p, reference, sos_controller, sos_prefilter, step_s, steps_per_sample,
                saturation_v, dead_band_compensation_v, anti_windup, method, rtol, sos_controller_r, sos_prefilter_r,
                scheduled):
    """Run the sampled loop for ``reference.size`` samples, in one call (the
    same run as :func:`start_loop` and :func:`advance_loop` in chunks, which
    :func:`hydrosize.closedloop.run` uses, so an interrupt is acted on between them).

    Parameters
    ----------
    y0 : ndarray
        Initial circuit state.
    p : ndarray
        Circuit parameter vector.
    reference : ndarray
        Reference velocity at each sample, m/s.
    sos_controller, sos_prefilter : ndarray
        ``(n, 6)`` second-order sections of C(z) and F(z).
    step_s : float
        Integration step, s.
    steps_per_sample : int
        Steps per controller sample.
    saturation_v : float
        The pump command is clipped to ``±saturation_v``, V.
    dead_band_compensation_v : float
        Added as ``sign(u) * value`` to every non-zero controller output, V.
    anti_windup : bool
        Hanus's conditioning (see :func:`controller_step`).
    method : int
        ``METHOD_RKC``, ``METHOD_TRBDF2`` or ``METHOD_RK4`` (the simulate integrators).
    rtol : float
        The substepping methods' tolerance (unused by RK4).
    sos_controller_r, sos_prefilter_r : ndarray
        The retraction pair (used only with ``scheduled``).
    scheduled : bool
        Schedule the pairs by the reference's sign (module docstring).

    Returns
    -------
    status : int
        ``STATUS_OK`` or why the run stopped.
    rows : int
        Samples recorded.
    failed_state : int
        Index of the state that failed, or -1.
    states, aux_out : ndarray
        Circuit state and auxiliary outputs at each sample.
    filtered, error, command, saturated : ndarray
        Prefiltered reference (m/s), error (m/s), pump command (V), and
        whether it saturated.
    active : ndarray of int8
        The pair in force at each sample (0 extension, 1 retraction).
    """
    n_samples = reference.shape[0]
    y, zc, zf, work, states, aux_out, filtered, error, command, saturated, position, zc_r, zf_r, active = start_loop(
        y0, p, n_samples, sos_controller.shape[0], sos_prefilter.shape[0], method, rtol, sos_controller_r.shape[0],
        sos_prefilter_r.shape[0])
    status, rows, bad = advance_loop(y, p, reference, sos_controller, sos_prefilter, step_s, steps_per_sample,
                                     saturation_v, dead_band_compensation_v, anti_windup, method, zc, zf, work,
                                     states, aux_out, filtered, error, command, saturated, position, n_samples,
                                     sos_controller_r, sos_prefilter_r, scheduled, zc_r, zf_r, active)
    return status, rows, bad, states, aux_out, filtered, error, command, saturated, active
