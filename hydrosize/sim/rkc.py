"""RKC: the second-order Runge–Kutta–Chebyshev method with error control (jitted).

An explicit method whose ``s`` stages stretch its stability interval along
the negative real axis to about ``0.653 (s^2 - 1)`` (van der Houwen and
Sommeijer 1980; Sommeijer, Shampine and Verwer 1997, "RKC: an explicit
solver for parabolic PDEs", J. Comput. Appl. Math. 88), so the cost of a
step grows with the square root of the stiffness instead of linearly as
for RK4. It fits configuration 1: the stiffness there is the chamber
pressure relaxing through an open POCV to the charge line (a real
eigenvalue of ~1.5e4 1/s at mid-stroke), while the oscillatory modes are
slow (the 40 Hz hydraulic-mechanical mode; the end stops while in
contact). Along the imaginary axis the damped RKC (``epsilon = 2/13``)
amplifies by ``1 + O((h omega)^4)`` a step: 2e-4 a step for ``h omega =
0.25``, far below the physical damping of those modes.

The stage count comes from a bound on the spectral radius: each pressure
node's ``K / V`` times the zero-pressure-drop conductance of every orifice
at the node fully open (:func:`spectral_radius_bound`), taken at the
start of each substep with a safety factor for the valves' area
gradients and pilot coupling. Sommeijer et al.'s embedded estimate
decides whether a substep is kept; substeps are ``h / 2^level`` as in
:mod:`hydrosize.sim.implicit`, so the run lands on the output grid, halves
where the estimate exceeds ``rtol`` (at a valve event, in contact with an
end stop) and doubles back where it is small.

The halving stops at ``h / 16`` (62.5 us at 1 ms), where a substep is kept
whatever its estimate. A valve whose full-open pressure is at or below its
cracking pressure snaps open (docs/model.md), and the circuit then chatters
on a discontinuous right-hand side: no step meets a tolerance there, and an
unbounded halving spent up to 30 times the work of a smooth run on such
designs (the optimiser meets many). At ``h / 16`` the cost is bounded by
about RK4's at 1e-4 s, and the shipped cases lose nothing measurable
(docs/benchmarks.md).
"""
import math

import numpy as np
from numba import njit

from hydrosize.circuits import layout as L
from hydrosize.circuits.components import CONTACT_FREQUENCY_RATIO
from hydrosize.circuits.rhs import circuit_rhs, circuit_rhs_inlined
from hydrosize.sim.implicit import (BASE, C_LEVEL, C_N_REJECTED, C_N_RHS, C_RTOL, C_U_K0, DELTA, F, K0,
                                    K1, K_SAVED, STAGE, TYPICAL, Y_SAVED, refresh_first_derivative)

__all__ = ["C", "COEFFICIENTS", "DAMPING", "GAMMA_T", "MAX_DEPTH", "MAX_STAGES", "MIN_STAGES", "MU", "MU_T",
           "N_COEFFICIENTS", "NU", "SAFETY", "STABILITY_PER_STAGE", "advance", "spectral_radius_bound",
           "stage_count", "start", "valve_spectral_radius"]

DAMPING = 2.0 / 13.0           # epsilon: keeps |R(z)| < 1 - epsilon/3 inside the interval
STABILITY_PER_STAGE = 0.653    # beta(s) ~ 0.653 (s^2 - 1) for epsilon = 2/13
SAFETY = 1.2                   # on the spectral-radius bound (area gradients, pilot coupling)
MAX_STAGES = 32                # beyond this the substep is halved instead
MAX_DEPTH = 4                  # smallest substep: 2^-4 of the step (see the module docstring)
MIN_STAGES = 2


@njit(cache=True)
def spectral_radius_bound(y, p):
    """Upper bound on the stiffest pressure node's eigenvalue, 1/s.

    A node's ``K_oil / V`` times the sum over its orifices of the slope of
    the regularised orifice law at zero pressure drop, ``C_d A_max
    sqrt(2/rho) / sqrt(dp_tr)``, the steepest it gets. Relief valves count
    only within two override bands of their setting.

    Parameters
    ----------
    y : ndarray
        The state: the position sets the chamber volumes, the node pressures
        whether a relief valve counts.
    p : ndarray
        Parameter vector (configuration 1 or 2).
    """
    k_oil = p[L.BULK_MODULUS]
    slope = p[L.DISCHARGE_COEFF] * p[L.SQRT_2_OVER_DENSITY] / math.sqrt(p[L.ORIFICE_TRANSITION])
    relief_near = p[L.RELIEF_SETTING] - 2.0 * p[L.RELIEF_OVERRIDE]
    x = y[L.X]
    volume_cap = p[L.VOLUME_A_MID] + p[L.CAP_AREA] * x
    volume_rod = p[L.VOLUME_B_MID] - p[L.ROD_AREA] * x
    floor = 1e-3 * (p[L.VOLUME_A_MID] + p[L.VOLUME_B_MID])
    volume_cap = max(volume_cap, floor)
    volume_rod = max(volume_rod, floor)
    pocv_a = p[L.POCV_A + L.POCV_AMAX]
    pocv_b = p[L.POCV_B + L.POCV_AMAX]
    if p[L.CONFIGURATION] == 2.0:
        cbv_a = p[L.CBV_A + L.CBV_AMAX] + p[L.CBV_A + L.CBV_CHECK_AMAX]
        cbv_b = p[L.CBV_B + L.CBV_AMAX] + p[L.CBV_B + L.CBV_CHECK_AMAX]
        node_a, node_b = y[L.P_NA], y[L.P_NB]
        area_na = pocv_a + cbv_a + (p[L.RELIEF_AMAX] if node_a > relief_near else 0.0)
        area_nb = pocv_b + cbv_b + (p[L.RELIEF_AMAX] if node_b > relief_near else 0.0)
        rho = max(cbv_a / volume_cap, cbv_b / volume_rod,
                  area_na / p[L.LINE_VOLUME_A], area_nb / p[L.LINE_VOLUME_B])
    else:
        area_a = pocv_a + (p[L.RELIEF_AMAX] if y[L.P_A] > relief_near else 0.0)
        area_b = pocv_b + (p[L.RELIEF_AMAX] if y[L.P_B] > relief_near else 0.0)
        rho = max(area_a / volume_cap, area_b / volume_rod)
    if p[L.VALVE_DYNAMICS] != 0.0:
        return max(k_oil * slope * rho, valve_spectral_radius(p))
    return k_oil * slope * rho


@njit(cache=True)
def valve_spectral_radius(p):
    """Bound on the eigenvalues of the dynamic valves' own states, 1/s.

    A poppet in contact with its seat or stop has the characteristic
    polynomial ``s^2 + 2 (zeta w + w_c) s + w^2 + w_c^2`` (``w_c`` the
    contact's natural frequency), whose roots are at most ``2 (zeta w + w_c)``
    in magnitude; a pilot lag adds ``1 / tau``.

    Parameters
    ----------
    p : ndarray
        Parameter vector.
    """
    bound = 0.0
    for block in L.DYN_BLOCKS:
        if p[block + L.DYN_LIFT_STATE] >= 0.0:
            omega = p[block + L.DYN_OMEGA]
            bound = max(bound, 2.0 * omega * (p[block + L.DYN_ZETA] + CONTACT_FREQUENCY_RATIO))
        if p[block + L.DYN_PILOT_STATE] >= 0.0:
            bound = max(bound, p[block + L.DYN_INV_PILOT_TAU])
    return bound


@njit(cache=True)
def stage_count(h, rho):
    """Fewest stages (at least two) whose stability interval covers ``h rho``.

    ``MAX_STAGES + 1`` where more than ``MAX_STAGES`` would be needed.

    Parameters
    ----------
    h : float
        The substep, s.
    rho : float
        Bound on the spectral radius, 1/s (:func:`spectral_radius_bound`).
    """
    root = math.sqrt(1.0 + h * rho / STABILITY_PER_STAGE)
    if not root < MAX_STAGES:
        return MAX_STAGES + 1
    return max(MIN_STAGES, int(math.ceil(root)))


@njit(cache=True)
def start(y, u_v, p, rtol, vec, aux, ctl):
    """Prepare the workspace for a run from ``y``.

    Fills the workspace in place: the first derivative at ``y``.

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
    vec : ndarray, shape (implicit.N_ROWS, n)
        The workspace's rows, laid out as :mod:`hydrosize.sim.implicit`'s.
    aux : ndarray
        Scratch for the right-hand side's auxiliary outputs, length ``layout.N_AUX``.
    ctl : ndarray, shape (implicit.N_CTL,)
        The scalars carried between steps and the work counters (``implicit.C_*``).
    """
    ctl[C_RTOL] = rtol
    ctl[C_LEVEL] = 0.0
    circuit_rhs(y, u_v, p, vec[K0], aux, False)
    ctl[C_N_RHS] += 1
    ctl[C_U_K0] = u_v


MU, NU, MU_T, GAMMA_T, C = 0, 1, 2, 3, 4   # columns of the coefficient table
N_COEFFICIENTS = 5


def _coefficient_table(max_stages):
    """The recurrence coefficients ``mu, nu, mu~, gamma~, c`` of stage ``j`` of
    the ``s``-stage method in ``table[s, j]`` (Sommeijer et al. 1997, eq. 2.5;
    ``c_j`` the stage's time as a fraction of the step), computed once: the
    four divisions a stage would otherwise make cost 28 ns, most of the 35 ns
    of a right-hand side (measured on one core)."""
    table = np.zeros((max_stages + 1, max_stages + 1, N_COEFFICIENTS))
    for s in range(MIN_STAGES, max_stages + 1):
        w0 = 1.0 + DAMPING / (s * s)
        t = np.zeros(s + 1)
        d = np.zeros(s + 1)
        e = np.zeros(s + 1)
        t[0], t[1], d[1] = 1.0, w0, 1.0
        for j in range(2, s + 1):
            t[j] = 2.0 * w0 * t[j - 1] - t[j - 2]
            d[j] = 2.0 * t[j - 1] + 2.0 * w0 * d[j - 1] - d[j - 2]
            e[j] = 4.0 * d[j - 1] + 2.0 * w0 * e[j - 1] - e[j - 2]
        w1 = d[s] / e[s]
        b = np.zeros(s + 1)
        b[2:] = e[2:] / d[2:] ** 2
        b[0] = b[1] = b[2]
        a = 1.0 - b * t
        table[s, 1, MU_T] = b[1] * w1
        table[s, 1, C] = b[1] * w1
        for j in range(2, s + 1):
            mu = 2.0 * b[j] * w0 / b[j - 1]
            nu = -b[j] / b[j - 2]
            mu_t = 2.0 * b[j] * w1 / b[j - 1]
            gamma_t = -a[j - 1] * mu_t
            table[s, j] = (mu, nu, mu_t, gamma_t,
                           mu * table[s, j - 1, C] + nu * table[s, j - 2, C] + mu_t + gamma_t)
    return table


COEFFICIENTS = _coefficient_table(MAX_STAGES)


@njit(cache=True)
def advance(y, h, u_start, u_end, p, vec, aux, ctl):
    """Advance ``y`` in place over one step ``h`` in substeps of ``h / 2^level``.

    Always True (the signature of :func:`hydrosize.sim.implicit.advance`):
    an explicit step cannot fail to converge. A substep that is not finite
    even at the smallest size ends the step with that state in ``y``.

    Each substep is one RKC step of ``s`` stages from ``y`` with ``vec[K0]``
    = f(y), written out here rather than called: a call and its row views
    of the workspace cost numba reference counts worth a fifth of a stage.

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
    vec : ndarray, shape (implicit.N_ROWS, n)
        The workspace's rows, laid out as :mod:`hydrosize.sim.implicit`'s.
    aux : ndarray
        Scratch for the right-hand side's auxiliary outputs, length ``layout.N_AUX``.
    ctl : ndarray, shape (implicit.N_CTL,)
        The scalars carried between steps and the work counters (``implicit.C_*``).
    """
    n = y.shape[0]
    total = 1 << MAX_DEPTH
    per_total = 1.0 / total   # exact (a power of two): multiplying by it divides
    done = 0
    level = int(ctl[C_LEVEL])
    rtol = ctl[C_RTOL]
    if ctl[C_U_K0] != u_start:
        refresh_first_derivative(y, u_start, p, vec, aux, ctl)
    f0 = vec[K0]
    fj = vec[K1]
    y_prev = vec[STAGE]       # Y_{j-1}
    y_prev2 = vec[BASE]       # Y_{j-2}
    while done < total:
        size = total >> level
        while done & (size - 1) != 0:   # done % size, size a power of two
            level += 1
            size = total >> level
        h_sub = h * size * per_total
        s = stage_count(h_sub, SAFETY * spectral_radius_bound(y, p))
        if s > MAX_STAGES:
            if level < MAX_DEPTH:
                level += 1
                continue
            s = MAX_STAGES
        u_a = u_start + (u_end - u_start) * done * per_total
        u_b = u_start + (u_end - u_start) * (done + size) * per_total
        mu1 = COEFFICIENTS[s, 1, MU_T]
        for i in range(n):
            vec[Y_SAVED, i] = y[i]
            vec[K_SAVED, i] = f0[i]
            y_prev2[i] = y[i]
            y_prev[i] = y[i] + mu1 * h_sub * f0[i]
        for j in range(2, s + 1):
            mu = COEFFICIENTS[s, j, MU]
            nu = COEFFICIENTS[s, j, NU]
            mu_t = COEFFICIENTS[s, j, MU_T]
            gamma_t = COEFFICIENTS[s, j, GAMMA_T]
            circuit_rhs_inlined(y_prev, u_a + COEFFICIENTS[s, j - 1, C] * (u_b - u_a), p, fj, aux, False)
            keep = 1.0 - mu - nu
            for i in range(n):
                y_new_i = (keep * y[i] + mu * y_prev[i] + nu * y_prev2[i]
                           + h_sub * (mu_t * fj[i] + gamma_t * f0[i]))
                y_prev2[i] = y_prev[i]
                y_prev[i] = y_new_i
        # The new state is in y_prev; f there, then Sommeijer et al.'s estimate
        # (12 (y_n - y_n+1) + 6 h (f_n + f_n+1)) / 15.
        circuit_rhs_inlined(y_prev, u_b, p, fj, aux, False)
        ctl[C_N_RHS] += s
        error = 0.0
        for i in range(n):
            est = (12.0 * (y[i] - y_prev[i]) + 6.0 * h_sub * (f0[i] + fj[i])) / 15.0
            scale = rtol * (max(abs(y[i]), abs(y_prev[i])) + vec[TYPICAL, i])
            ratio = abs(est) / scale
            if not ratio < math.inf:
                ratio = math.inf
            if ratio > error:
                error = ratio
            y[i] = y_prev[i]
            f0[i] = fj[i]
        # Across a jump of the right-hand side (an end stop's damper engaging)
        # the local error is O(h): the smallest substep is kept. A non-finite
        # one ends the step; the caller's state check names the state.
        if error <= 1.0 or level == MAX_DEPTH:
            if not error < math.inf:
                ctl[C_LEVEL] = level
                ctl[C_U_K0] = math.nan
                return True
            done += size
            # Second order: doubling the step multiplies the local error by ~8.
            if error < 0.1 and level > 0:
                level -= 1
            continue
        ctl[C_N_REJECTED] += 1
        for i in range(n):
            y[i] = vec[Y_SAVED, i]
            f0[i] = vec[K_SAVED, i]
        level += 1
        while error > 8.0 and error < math.inf and level < MAX_DEPTH:
            error /= 8.0
            level += 1
    ctl[C_LEVEL] = level
    ctl[C_U_K0] = u_end
    return True
