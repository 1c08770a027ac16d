"""TR-BDF2 with Newton iterations and local substepping (jitted).

TR-BDF2 (Bank et al. 1985; Hosea and Shampine 1996) is a trapezoidal stage
to ``t + gamma h`` followed by a BDF2 stage to ``t + h`` (``gamma = 2 -
sqrt(2)``), written here as a stiffly accurate ESDIRK method whose last
stage derivative is the next step's first. It is L-stable and second
order, so the stiff pressure modes of the small line nodes (eigenvalues
~1e5 1/s) neither limit the step nor ring, while the 30-75 Hz modes of
the circuits keep their amplitude: its damping of a 75 Hz mode at a 1 ms
step is 0.2 1/s, at 28 Hz 0.004 1/s.

Each implicit stage is solved by simplified Newton iterations that
re-evaluate the full right-hand side every iteration, so a valve that
opens inside the step is seen. The iterations start from predictors that
extrapolate the derivative (along its rate of change over the last
substep for the first stage, through the first two stages for the
second), which leaves about 1.2 iterations a stage. They stop when the
estimated remaining error is ``NEWTON_KAPPA`` of the tolerance (Hairer and
Wanner's test). The Jacobian is a forward difference, reused across steps
while Newton contracts fast (rate below 0.3), and retaken at the current
iterate when Newton stops converging (a valve opened or closed since it
was taken). Newton's iteration matrix ``I - d h J`` is inverted explicitly
(Gauss-Jordan; a 7x7 mat-vec per iteration) and kept per substep depth.

Hosea and Shampine's embedded third-order estimate, filtered by ``(I - d
h J)^-1`` so stiff components do not overstate it, decides whether a
substep is kept; where Newton fails or the estimate exceeds the
tolerance the substep is halved (down to ``2^-MAX_DEPTH`` of the
output-aligned step), where it is small the next one doubles again. So
the run never diverges at a kink, and small substeps are spent only at
valve events and inside limit cycles.

A whole step is one function, :func:`advance`, with the right-hand side
inlined: numba reference-counts every array passed to a call and every
row view of the workspace, and with the dozen calls a substep used to
make that cost more than the arithmetic (docs/benchmarks.md).
"""
import math

import numpy as np
from numba import njit

from hydrosize.circuits.rhs import circuit_rhs, circuit_rhs_inlined

__all__ = ["BASE", "C2", "C_ETA", "C_J_FRESH", "C_J_STALE", "C_LEVEL", "C_N_FACTOR",
           "C_N_JACOBIAN", "C_N_REJECTED", "C_N_RHS", "C_RTOL", "C_SLOT_H", "C_U_K0", "D", "DELTA", "E1",
           "E2", "E3", "F", "F_PROBE", "INV_C2", "INVERSE", "JAC", "K0", "K1", "K2", "K_SAVED", "MAX_DEPTH",
           "N_CTL", "N_MATS", "N_ROWS", "NEWTON_KAPPA", "NEWTON_MAX_ITERATIONS", "PROBE", "ROUND_OFF",
           "SCRATCH", "SLOPE", "SQRT2", "STAGE", "TYPICAL", "W", "WEIGHT", "Y_SAVED", "advance",
           "refresh_first_derivative", "start"]

SQRT2 = math.sqrt(2.0)
D = 1.0 - 0.5 * SQRT2          # diagonal coefficient (gamma / 2)
W = 0.25 * SQRT2               # BDF2-stage weights of the first two stages
C2 = 2.0 * D                   # time of the trapezoidal stage, fraction of the step
INV_C2 = 1.0 / C2
# Error weights: b - b_hat with Hosea and Shampine's third-order b_hat.
E1 = W - (1.0 - W) / 3.0
E2 = W - (3.0 * W + 1.0) / 3.0
E3 = D - D / 3.0

MAX_DEPTH = 10                 # smallest substep: 2^-10 of the step
NEWTON_MAX_ITERATIONS = 6
NEWTON_KAPPA = 0.1             # Newton stops at this fraction of the error tolerance
ROUND_OFF = 2.2e-16

# Scalars carried between steps, and work counters, in ``ctl``.
C_RTOL = 0
C_ETA = 1                      # Newton's convergence-rate factor, carried over
C_J_FRESH = 2                  # 1 if the Jacobian was taken during this substep
C_J_STALE = 3                  # 1 if the Jacobian should be retaken before the next substep
C_LEVEL = 4                    # substep depth the last step ended at
C_N_RHS = 5                    # counters: right-hand-side evaluations,
C_N_JACOBIAN = 6               # Jacobians, inversions, rejected substeps
C_N_FACTOR = 7
C_N_REJECTED = 8
C_SLOT_H = 9                   # per depth: the step its inverse was made for (0: none)
C_U_K0 = C_SLOT_H + MAX_DEPTH + 1  # the command vec[K0] was evaluated at
N_CTL = C_U_K0 + 1


# The workspace is four arrays (vec, mats, aux, ctl) indexed by the
# constants below, not one array per quantity: numba counts references to
# every array passed to a call, and with a dozen arrays that cost more than
# the right-hand side. Rows of ``vec`` (each of the state's length):
K0, K1, K2 = 0, 1, 2           # stage derivatives
STAGE = 3                      # the stage being solved
BASE = 4                       # its known part
F = 5                          # right-hand side at the stage
DELTA = 6                      # Newton update, then the error estimate
PROBE = 7                      # finite-difference probe (also Newton's residual and
                               # the raw error estimate) and its derivative
F_PROBE = 8
TYPICAL = 9                    # typical magnitude of each state
WEIGHT = 10                    # 1 / (rtol * error scale)
Y_SAVED = 11                   # state and derivative before a substep, for a retry
K_SAVED = 12
SLOPE = 13                     # rate of change of the derivative over the last substep
N_ROWS = 14
# ``mats``: J, scratch for the inversion, then the inverse of I - d h J for
# each substep depth (a 7x7 mat-vec is cheaper than two triangular solves,
# and keeping one per depth saves inverting again where substeps change size).
JAC, SCRATCH, INVERSE = 0, 1, 2
N_MATS = INVERSE + MAX_DEPTH + 1


@njit(cache=True)
def _jacobian_at(y, u_v, p, vec, mats, aux, ctl):
    """Forward-difference Jacobian at ``y``; leaves ``f(y)`` in ``vec[F]``."""
    n = y.shape[0]
    f = vec[F]
    probe = vec[PROBE]
    f_probe = vec[F_PROBE]
    circuit_rhs(y, u_v, p, f, aux, False)
    for j in range(n):
        for i in range(n):
            probe[i] = y[i]
        dy = 1.5e-8 * max(abs(y[j]), vec[TYPICAL, j])
        probe[j] = y[j] + dy
        circuit_rhs(probe, u_v, p, f_probe, aux, False)
        for i in range(n):
            mats[JAC, i, j] = (f_probe[i] - f[i]) / dy
    ctl[C_N_RHS] += n + 1
    ctl[C_N_JACOBIAN] += 1
    ctl[C_SLOT_H:C_SLOT_H + MAX_DEPTH + 1] = 0.0
    ctl[C_J_FRESH] = 1.0
    ctl[C_J_STALE] = 0.0


@njit(cache=True)
def _invert(h, level, mats, ctl):
    """Make ``mats[INVERSE + level]`` the inverse of ``I - d h J`` (Gauss-Jordan
    with partial pivoting, ``mats[SCRATCH]`` reduced to the identity); False
    if singular."""
    n = mats.shape[1]
    a = mats[SCRATCH]
    inverse = mats[INVERSE + level]
    for i in range(n):
        for j in range(n):
            a[i, j] = -D * h * mats[JAC, i, j]
            inverse[i, j] = 0.0
        a[i, i] += 1.0
        inverse[i, i] = 1.0
    ctl[C_N_FACTOR] += 1
    for k in range(n):
        best = k
        for i in range(k + 1, n):
            if abs(a[i, k]) > abs(a[best, k]):
                best = i
        if a[best, k] == 0.0:
            ctl[C_SLOT_H + level] = 0.0
            return False
        if best != k:
            for j in range(n):
                a[k, j], a[best, j] = a[best, j], a[k, j]
                inverse[k, j], inverse[best, j] = inverse[best, j], inverse[k, j]
        pivot = 1.0 / a[k, k]
        for j in range(n):
            a[k, j] *= pivot
            inverse[k, j] *= pivot
        for i in range(n):
            factor = a[i, k]
            if i == k or factor == 0.0:
                continue
            for j in range(n):
                a[i, j] -= factor * a[k, j]
                inverse[i, j] -= factor * inverse[k, j]
    ctl[C_SLOT_H + level] = h
    return True


@njit(cache=True)
def start(y, u_v, p, rtol, vec, mats, aux, ctl):
    """Prepare the workspace for a run from ``y``.

    Fills the workspace in place: the Jacobian and the first derivative at ``y``.

    Parameters
    ----------
    y : ndarray
        The state the run starts from (``n`` states).
    u_v : float
        The command at the start, V.
    p : ndarray
        Parameter vector.
    rtol : float
        Relative tolerance on the embedded error estimate.
    vec : ndarray, shape (N_ROWS, n)
        The workspace's rows (stage derivatives, ``TYPICAL``, weights, ...);
        its ``TYPICAL`` row already set (the Jacobian's probes are sized by it).
    mats : ndarray, shape (N_MATS, n, n)
        The Jacobian, the inversion's scratch and Newton's inverse per substep depth.
    aux : ndarray
        Scratch for the right-hand side's auxiliary outputs, length ``layout.N_AUX``.
    ctl : ndarray, shape (N_CTL,)
        The scalars carried between steps and the work counters (``C_*``).
    """
    ctl[C_RTOL] = rtol
    ctl[C_ETA] = 1.0
    ctl[C_LEVEL] = 0.0
    _jacobian_at(y, u_v, p, vec, mats, aux, ctl)
    vec[K0] = vec[F]
    vec[SLOPE] = 0.0
    ctl[C_U_K0] = u_v


@njit(cache=True)
def refresh_first_derivative(y, u_v, p, vec, aux, ctl):
    """Re-evaluate ``vec[K0]`` (the derivative carried over from the last
    step) if the command jumped since: a zero-order-hold controller output
    changes at each sample, and the carried value would lag it a step.

    Parameters
    ----------
    y : ndarray
        The current state (``n`` states).
    u_v : float
        The command now, V.
    p : ndarray
        Parameter vector.
    vec : ndarray, shape (N_ROWS, n)
        The workspace's rows (stage derivatives, ``TYPICAL``, weights, ...).
    aux : ndarray
        Scratch for the right-hand side's auxiliary outputs, length ``layout.N_AUX``.
    ctl : ndarray, shape (N_CTL,)
        The scalars carried between steps and the work counters (``C_*``).
    """
    if ctl[C_U_K0] != u_v:
        circuit_rhs(y, u_v, p, vec[K0], aux, False)
        ctl[C_N_RHS] += 1
        ctl[C_U_K0] = u_v
        vec[SLOPE] = 0.0


@njit(cache=True)
def advance(y, h, u_start, u_end, p, vec, mats, aux, ctl):
    """Advance ``y`` in place over one step ``h``, in substeps of
    ``h / 2^level`` where Newton fails or the error estimate is too large.

    Returns True on success; on failure ``y`` is the state after the last
    substep that succeeded and ``vec[DELTA]`` the failed Newton update.

    Parameters
    ----------
    y : ndarray
        The state (``n`` states), advanced in place.
    h : float
        The step, s.
    u_start, u_end : float
        The command at the step's start and end, V, linear in between.
    p : ndarray
        Parameter vector.
    vec : ndarray, shape (N_ROWS, n)
        The workspace's rows (stage derivatives, ``TYPICAL``, weights, ...).
    mats : ndarray, shape (N_MATS, n, n)
        The Jacobian, the inversion's scratch and Newton's inverse per substep depth.
    aux : ndarray
        Scratch for the right-hand side's auxiliary outputs, length ``layout.N_AUX``.
    ctl : ndarray, shape (N_CTL,)
        The scalars carried between steps and the work counters (``C_*``).
    """
    n = y.shape[0]
    rtol = ctl[C_RTOL]
    total = 1 << MAX_DEPTH
    per_total = 1.0 / total   # exact (a power of two): multiplying by it divides
    done = 0
    level = int(ctl[C_LEVEL])
    if ctl[C_U_K0] != u_start:
        refresh_first_derivative(y, u_start, p, vec, aux, ctl)
    stage = vec[STAGE]
    f = vec[F]
    while done < total:
        size = total >> level
        while done & (size - 1) != 0:   # done % size, size a power of two
            level += 1            # a longer substep must start on its own grid
            size = total >> level
        h_sub = h * size * per_total
        hd = D * h_sub
        # Reciprocals once, so the loops below multiply.
        inv_hd = 1.0 / hd
        inv_bdf_span = 1.0 / ((1.0 - C2) * h_sub)
        u_a = u_start + (u_end - u_start) * done * per_total
        u_b = u_start + (u_end - u_start) * (done + size) * per_total
        for i in range(n):
            vec[Y_SAVED, i] = y[i]
            vec[K_SAVED, i] = vec[K0, i]
            vec[WEIGHT, i] = 1.0 / (rtol * (abs(y[i]) + vec[TYPICAL, i]))
        ctl[C_J_FRESH] = 0.0
        # Newton's carried rate, relaxed towards 1 once a step (Hairer and Wanner).
        ctl[C_ETA] = max(ctl[C_ETA], ROUND_OFF) ** 0.8
        if ctl[C_J_STALE] == 1.0:
            _jacobian_at(y, u_a, p, vec, mats, aux, ctl)
        # Trapezoidal stage to t + C2 h, predicted along the derivative's
        # last rate of change; then the BDF2 stage to t + h, predicted with
        # the derivative extrapolated from the first two stages.
        for i in range(n):
            k0 = vec[K0, i]
            vec[BASE, i] = y[i] + hd * k0
            stage[i] = y[i] + C2 * h_sub * (k0 + hd * vec[SLOPE, i])
        converged = True
        for which in range(2):
            if which == 0:
                u_v = u_a + C2 * (u_b - u_a)
            else:
                u_v = u_b
                for i in range(n):
                    k0 = vec[K0, i]
                    k1 = (stage[i] - vec[BASE, i]) * inv_hd
                    vec[K1, i] = k1
                    vec[BASE, i] = y[i] + W * h_sub * (k0 + k1)
                    stage[i] = vec[BASE, i] + hd * (k0 + (k1 - k0) * INV_C2)
            # Simplified Newton on stage = base + d h f(stage); the Jacobian
            # is retaken at the current iterate once if it was stale.
            converged = False
            for attempt in range(2):
                if ctl[C_SLOT_H + level] != h_sub:
                    if not _invert(h_sub, level, mats, ctl):
                        break
                slot = INVERSE + level
                eta = ctl[C_ETA]
                previous = 0.0
                for iteration in range(NEWTON_MAX_ITERATIONS):
                    circuit_rhs_inlined(stage, u_v, p, f, aux, False)
                    ctl[C_N_RHS] += 1
                    for i in range(n):
                        vec[PROBE, i] = vec[BASE, i] + hd * f[i] - stage[i]
                    norm = 0.0
                    for i in range(n):
                        delta = 0.0
                        for j in range(n):
                            delta += mats[slot, i, j] * vec[PROBE, j]
                        vec[DELTA, i] = delta
                        stage[i] += delta
                        scaled = abs(delta) * vec[WEIGHT, i]
                        if not scaled <= norm:      # written so that a nan propagates
                            norm = scaled
                    if not norm < 1e300:
                        break
                    if iteration > 0:
                        theta = norm / previous
                        if theta >= 0.99:
                            break
                        eta = theta / (1.0 - theta)
                        if theta > 0.3:
                            ctl[C_J_STALE] = 1.0
                    previous = norm
                    if eta * norm <= NEWTON_KAPPA or norm <= 1e-10:
                        ctl[C_ETA] = eta
                        converged = True
                        break
                if converged or ctl[C_J_FRESH] == 1.0:
                    break
                # A valve opened or closed since the Jacobian was taken: retake it here.
                _jacobian_at(stage.copy(), u_v, p, vec, mats, aux, ctl)
                ctl[C_ETA] = 1.0
            if not converged:
                break
        if converged:
            # Hosea and Shampine's estimate, filtered by (I - d h J)^-1.
            slot = INVERSE + level
            for i in range(n):
                k2 = (stage[i] - vec[BASE, i]) * inv_hd
                vec[K2, i] = k2
                vec[PROBE, i] = h_sub * (E1 * vec[K0, i] + E2 * vec[K1, i] + E3 * k2)
            error = 0.0
            for i in range(n):
                estimate = 0.0
                for j in range(n):
                    estimate += mats[slot, i, j] * vec[PROBE, j]
                vec[DELTA, i] = estimate
                scaled = abs(estimate) * vec[WEIGHT, i]
                if not scaled <= error:             # a nan estimate rejects the step
                    error = scaled
            for i in range(n):
                y[i] = stage[i]
                vec[K0, i] = vec[K2, i]
        else:
            error = math.inf
        # The smallest substep is kept whatever its estimate once Newton has
        # converged: across a jump of the right-hand side (an end stop's damper
        # engaging) the local error is O(h) and no halving meets the tolerance.
        if error <= 1.0 or (level == MAX_DEPTH and error < math.inf):
            done += size
            for i in range(n):
                vec[SLOPE, i] = (vec[K2, i] - vec[K1, i]) * inv_bdf_span
            # Second order: doubling the step multiplies the local error by ~8.
            if error < 0.1 and level > 0:
                level -= 1
            continue
        ctl[C_N_REJECTED] += 1
        for i in range(n):
            y[i] = vec[Y_SAVED, i]
            vec[K0, i] = vec[K_SAVED, i]
        # Halve once per factor 8 of excess error (local error ~ h^3); once if Newton failed.
        level += 1
        while error > 8.0 and error < math.inf and level < MAX_DEPTH:
            error /= 8.0
            level += 1
        if level > MAX_DEPTH:
            ctl[C_LEVEL] = MAX_DEPTH
            return False
    ctl[C_LEVEL] = level
    ctl[C_U_K0] = u_end
    return True
